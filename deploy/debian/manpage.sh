#!/bin/sh
# Writes the man page needlerl(1), in roff, from the built binary's --help and that of each of
# its subcommands, so the page says what the binary does (the build runs it: cmake/Install.cmake).
#   manpage.sh BINARY VERSION DATE > needlerl.1
set -eu
bin=$1
version=$2
date=$3

# One command's --help (CLI11's layout) as roff: its description line (dropped with "skip": the
# top level's is the NAME line), usage line, then each "Section:" block with every
# "  name  description" entry as a tagged paragraph. Backslashes are escaped, a line starting
# with a dot or quote is guarded, and the hyphens of option names are minus signs.
help_to_roff() {
  awk -v first="${1:-keep}" '
    function esc(s) { gsub(/\\/, "\\e", s); return s }
    function text(s) { s = esc(s); if (s ~ /^[.\047]/) s = "\\&" s; return s }
    function opt(s) { s = esc(s); gsub(/-/, "\\-", s); return s }
    NR == 1 && first == "skip" { next }
    /^Exit status/ { exit }
    /^Usage: / { sub(/^Usage: [^ ]*/, ""); printf ".PP\n\\fBneedlerl\\fR%s\n", text($0); next }
    /^$/ { next }
    /^[A-Z][A-Za-z]*:$/ { printf ".PP\n\\fI%s\\fR\n", text($0); next }
    /^  [^ ]/ {
      line = substr($0, 3)
      if (match(line, /  +/)) {
        name = substr(line, 1, RSTART - 1); desc = substr(line, RSTART + RLENGTH)
      } else {
        name = line; desc = ""
      }
      printf ".TP\n\\fB%s\\fR\n", opt(name)
      if (desc != "") print text(desc)
      next
    }
    /^[^ ]/ { printf ".PP\n%s\n", text($0); next }
    { sub(/^ +/, ""); print text($0) }
  '
}

top=$("$bin" --help)
summary=$(printf '%s\n' "$top" | sed -n '1s/^needlerl: //p')
subcommands=$(printf '%s\n' "$top" | awk '/^Subcommands:$/ { on = 1; next } /^[^ ]/ { on = 0 } on && /^  [^ ]/ { print $1 }')

cat <<ROFF
.TH NEEDLERL 1 "$date" "needlerl $version" "User Commands"
.SH NAME
needlerl \\- $summary
.SH SYNOPSIS
.B needlerl
.I subcommand
.RI [ options ]
.SH DESCRIPTION
needlerl learns surgical needle pick\\-and\\-place with TD3 and hindsight experience replay, and
serves that as an experiment daemon:
.B needlerl serve
runs the HTTP API, the dashboard and the job queue (SQLite);
.B needlerl job
is its client from a shell (submit, list, status, logs, wait, cancel (or stop), retry, delete, download,
report), over the HTTP API alone; the other subcommands run one job in the foreground, evaluate
a policy, benchmark, or run one job for a remote daemon as a Slurm batch step.
.SH OPTIONS
ROFF
printf '%s\n' "$top" | help_to_roff skip
echo ".SH SUBCOMMANDS"
# Each subcommand, and each action of one that has them (needlerl job submit, ...).
for sub in $subcommands; do
  help=$("$bin" "$sub" --help)
  echo ".SS $sub"
  printf '%s\n' "$help" | help_to_roff
  actions=$(printf '%s\n' "$help" | awk '/^Subcommands:$/ { on = 1; next } /^[^ ]/ { on = 0 } on && /^  [^ ]/ { sub(/,$/, "", $1); print $1 }')
  for action in $actions; do
    echo ".SS $sub $action"
    "$bin" "$sub" "$action" --help | help_to_roff
  done
done
# The one exit-code table, as --help prints it (base/exit_codes.h).
echo ".SH EXIT STATUS"
echo "Every subcommand exits with one of these codes (job wait, job submit \\-\\-wait and run exit"
echo "with the job's outcome, as sbatch \\-\\-wait does):"
printf '%s\n' "$top" | awk '
  /^Exit status/ { on = 1; next }
  on && /^  [0-9]/ { code = $1; sub(/^  [0-9]+ +/, ""); gsub(/\\/, "\\e"); gsub(/-/, "\\-"); printf ".TP\n.B %s\n%s\n", code, $0 }
'
cat <<'ROFF'
.PP
The systemd unit does not restart the daemon after 2 or 78 (RestartPreventExitStatus).
.SH ENVIRONMENT
A value on the command line wins over the config file, which wins over these.
.TP
.B NEEDLERL_LISTEN\fR, \fBNEEDLERL_DATA\fR, \fBNEEDLERL_WORKERS\fR, \fBNEEDLERL_WEB
.BR serve 's
\fB\-\-listen\fR, \fB\-\-data\fR (also export\-study's), \fB\-\-workers\fR and \fB\-\-web\fR
.TP
.B NEEDLERL_CONFIG
the config file (TOML, a section per subcommand), instead of
.I $XDG_CONFIG_HOME/needlerl/config.toml
.TP
.B NEEDLERL_URL\fR, \fBNEEDLERL_TOKEN_FILE
.BR job 's
daemon and token file (default http://127.0.0.1:8080)
.TP
.B STATE_DIRECTORY
set by systemd (StateDirectory=): the service's data directory when no \fB\-\-data\fR is given;
otherwise the data directory is \fI$XDG_DATA_HOME/needlerl\fR (\fI~/.local/share/needlerl\fR)
.TP
.B NEEDLERL_TOKEN
the bearer token, when no \fB\-\-token\-file\fR is given and no systemd credential is passed
(also the client's, without \fBNEEDLERL_TOKEN_FILE\fR)
.TP
.B CREDENTIALS_DIRECTORY
set by systemd (LoadCredential=token:FILE): the daemon reads its token from the file token in it
.TP
.B NOTIFY_SOCKET
set by systemd for a Type=notify unit: the daemon reports READY=1 there once it serves
.SH FILES
.TP
.I /etc/default/needlerl
the service's listen address, workers and extra options
.TP
.I /etc/needlerl/token
the service's bearer token (passed to it as a systemd credential)
.TP
.I /var/lib/needlerl
the service's data directory: needlerl.db, its backups before each migration
(needlerl.db.v\fIN\fR.\fItime\fR.bak), checkpoints and episode logs
.TP
.I ~/.config/needlerl/config.toml
options read at start when the file exists, e.g. \fB[serve]\fR listen = "0.0.0.0:8080",
\fB[job]\fR url = "http://host:8080"
.TP
.I /usr/share/needlerl/web
the dashboard, which an installed needlerl serves without \fB\-\-web\fR
.TP
.I /usr/share/needlerl/slurm/README.md
running jobs on a Slurm cluster, and one token and user shared by its nodes
.SH SEE ALSO
.BR systemctl (1),
.BR journalctl (1),
.BR sbatch (1)
ROFF
