# bash completion for needlerl (installed as /usr/share/bash-completion/completions/needlerl).
# Subcommands and options are read from the binary's own --help (once per command per shell), so
# they cannot drift from it; option values come from their fixed lists, files from the disk, and
# job ids from `needlerl job list` (the daemon at $NEEDLERL_URL, asked for at most 2 s).
# Needs nothing but bash (not the bash-completion package's helpers).

declare -gA _needlerl_help_cache

# _needlerl_help WORDS...: `needlerl WORDS --help`, cached.
_needlerl_help() {
  local key="needlerl $*"
  if [[ -z ${_needlerl_help_cache[$key]+set} ]]; then
    _needlerl_help_cache[$key]=$("${_needlerl_bin:-needlerl}" "$@" --help 2>/dev/null)
  fi
  printf '%s\n' "${_needlerl_help_cache[$key]}"
}

# _needlerl_subcommands WORDS...: the subcommands of `needlerl WORDS`, aliases too ("  cancel,
# stop    Cancel jobs..." lists two).
_needlerl_subcommands() {
  _needlerl_help "$@" | awk '/^Subcommands:$/ { on = 1; next } /^[^ ]/ { on = 0 }
    on && /^  [^ ]/ { split($0, parts, /  +/); n = split(parts[2], names, /, */); for (i = 1; i <= n; i++) print names[i] }'
}

# _needlerl_options WORDS...: the options of `needlerl WORDS` (with job's own after an action).
_needlerl_options() {
  { _needlerl_help "$@"; [[ $1 == job && $# -gt 1 ]] && _needlerl_help job; } |
    grep -oE '^ +(-[a-zA-Z],)?--[a-z0-9-]+|^ +-[a-zA-Z]\b' | tr ',' '\n' | tr -d ' ' | sort -u
}

_needlerl_job_ids() {
  timeout 2 "${_needlerl_bin:-needlerl}" job list --limit 100 2>/dev/null | awk 'NR > 1 { print $1 }'
}

_needlerl() {
  local cur=${COMP_WORDS[COMP_CWORD]} prev=${COMP_WORDS[COMP_CWORD - 1]}
  _needlerl_bin=${COMP_WORDS[0]}
  # The subcommand path so far: `needlerl job submit ...` is (job submit).
  local path=() i word
  for ((i = 1; i < COMP_CWORD; i++)); do
    word=${COMP_WORDS[i]}
    [[ $word == -* ]] && continue
    if _needlerl_subcommands "${path[@]}" | grep -qx -- "$word"; then path+=("$word"); fi
  done
  case $prev in
    --state) mapfile -t COMPREPLY < <(compgen -W "waiting queued running succeeded failed cancelled" -- "$cur"); return ;;
    --kind) mapfile -t COMPREPLY < <(compgen -W "prior target ablation eval" -- "$cur"); return ;;
    --format) mapfile -t COMPREPLY < <(compgen -W "md csv json" -- "$cur"); return ;;
    --log-level) mapfile -t COMPREPLY < <(compgen -W "trace debug info warn error off" -- "$cur"); return ;;
    --log-format) mapfile -t COMPREPLY < <(compgen -W "text json" -- "$cur"); return ;;
    --executor) mapfile -t COMPREPLY < <(compgen -W "local slurm" -- "$cur"); return ;;
    --data | --web | --out | --study) mapfile -t COMPREPLY < <(compgen -d -- "$cur"); return ;;
    --token-file | --config | --slurm-template | -o | --output) mapfile -t COMPREPLY < <(compgen -f -- "$cur"); return ;;
    --url | --listen | --checkpoint | --parent | --limit | --timeout | --parallel | --workers) return ;;
  esac
  if [[ $cur == -* ]]; then
    mapfile -t COMPREPLY < <(compgen -W "$(_needlerl_options "${path[@]}")" -- "$cur")
    return
  fi
  local subs
  subs=$(_needlerl_subcommands "${path[@]}")
  if [[ -n $subs ]]; then
    mapfile -t COMPREPLY < <(compgen -W "$subs" -- "$cur")
    return
  fi
  case "${path[*]}" in
    run | "job submit") mapfile -t COMPREPLY < <(compgen -f -X '!*.json' -- "$cur"; compgen -d -- "$cur"; [[ -z $cur ]] && echo -) ;;
    eval) mapfile -t COMPREPLY < <(compgen -f -- "$cur") ;;
    bench) mapfile -t COMPREPLY < <(compgen -W "sim learner server" -- "$cur") ;;
    "job "*) mapfile -t COMPREPLY < <(compgen -W "$(_needlerl_job_ids)" -- "$cur") ;;
  esac
}

complete -F _needlerl needlerl
