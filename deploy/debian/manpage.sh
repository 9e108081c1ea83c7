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
    { sub(/^ +/, ""); print text($0) }
  '
}

top=$("$bin" --help)
summary=$(printf '%s\n' "$top" | sed -n '1s/^needlerl: //p')
subcommands=$(printf '%s\n' "$top" | awk '/^Subcommands:$/ { on = 1; next } on && /^  [^ ]/ { print $1 }')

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
runs the HTTP API, the dashboard and the job queue (SQLite); the other subcommands run one job
in the foreground, evaluate a policy, benchmark, or run one job for a remote daemon as a Slurm
batch step.
.SH OPTIONS
ROFF
printf '%s\n' "$top" | help_to_roff skip
echo ".SH SUBCOMMANDS"
for sub in $subcommands; do
  help=$("$bin" "$sub" --help)
  echo ".SS $sub"
  printf '%s\n' "$help" | help_to_roff
done
cat <<'ROFF'
.SH EXIT STATUS
0 on success.
.B needlerl serve
exits with 78 (EX_CONFIG) on a configuration error: a bad option, a token that cannot be read,
a data directory that cannot be used, or a database migrated by a newer needlerl (the systemd
unit does not restart on it); with 2 when the data directory is in use by another daemon or the
port cannot be bound.
.SH ENVIRONMENT
.TP
.B NEEDLERL_TOKEN
the bearer token, when no \fB\-\-token\-file\fR is given and no systemd credential is passed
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
.I /usr/share/needlerl/slurm/README.md
running jobs on a Slurm cluster, and one token and user shared by its nodes
.SH SEE ALSO
.BR systemctl (1),
.BR journalctl (1),
.BR sbatch (1)
ROFF
