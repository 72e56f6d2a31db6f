#!/usr/bin/env bash
# Fails if the service's sources can reach a shell: system(), popen(), the exec* variants that
# search PATH or take a shell command, posix_spawnp, wordexp, or a literal /bin/sh or "sh -c".
# Workers are started with fork + execv of an absolute path and an argument vector only.
# Usage: tests/reliability/no_shell.sh [REPO_ROOT]
set -euo pipefail
root="${1:-$(cd "$(dirname "$0")/../.." && pwd)}"
pattern='(^|[^_[:alnum:]])(std::)?(system|popen|execlp|execvp|execvpe|execl|execle|posix_spawnp|wordexp)[[:space:]]*\(|/bin/(ba|da)?sh|"sh"|sh -c'
hits=$(grep -rnE "$pattern" --include='*.cpp' --include='*.hpp' --include='*.h' --include='*.cc' \
         "$root/api" "$root/db" "$root/engine" "$root/orchestrator" 2>/dev/null |
       # The one allowed: the Slurm array task's batch script, constant text handed to sbatch as
       # a file (a batch script is how Slurm runs anything); spreadsense never runs it itself,
       # and every value reaches it as a quoted argument (orchestrator/execution/slurm_executor.cpp).
       grep -vE 'orchestrator/execution/slurm_executor\.cpp:[0-9]+:  static const std::string script = R"SH\(#!/bin/bash$' || true)
if [ -n "$hits" ]; then
  echo "no_shell: the service's sources reach a shell or a PATH search:"; echo "$hits"; exit 1
fi
# The one exec in the service: execv of the worker binary, with argv built from checked values.
execs=$(grep -rnE '(^|[^_[:alnum:].>])(::)?(execv|execve|execvpe|execl|execle|execlp|execvp|fexecve)[[:space:]]*\(' --include='*.cpp' "$root/api" "$root/db" \
          "$root/engine" "$root/orchestrator" | grep -v '::execv(argv\[0\], argv.data())' || true)
if [ -n "$execs" ]; then
  echo "no_shell: unexpected exec call(s), review them and update this check:"; echo "$execs"; exit 1
fi
n=$(find "$root/api" "$root/db" "$root/engine" "$root/orchestrator" -name '*.[ch]pp' | wc -l)
echo "no_shell: $n source files, no system/popen/exec*p/sh -c; the only exec is execv of the worker"
