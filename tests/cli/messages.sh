#!/usr/bin/env bash
# The command line's refusals and help as a user meets them: for each invocation, the exit
# status (engine/worker/exit_code.hpp: 0 ok, 2 invalid input) and the line that explains it,
# as the usage texts and messages in the subcommands' sources state them. Runs no simulation
# and starts no server (every serve case is refused before it opens the store).
#   tests/cli/messages.sh BUILD/spreadsense     exit status 0 when every case matches
# SS_CLI_DUMP=FILE also appends each case's full stdout and stderr to FILE (to compare two
# binaries by hand).
set -uo pipefail
bin="${1:?usage: tests/cli/messages.sh PATH/TO/spreadsense}"
tmp="$(mktemp -d /tmp/ss-cli-messages.XXXXXX)"
trap 'rm -rf "$tmp"' EXIT
cd "$tmp" || exit 1
: > empty.db   # an existing file: the store opens it as a new, empty database
failed=0
cases=0

# expect CODE STREAM LINE ARGS...: exit status CODE and LINE as a whole line of STREAM
# (out or err); LINE "" checks the status only.
expect() {
  local code="$1" stream="$2" line="$3"
  shift 3
  cases=$((cases + 1))
  "$bin" "$@" > out.txt 2> err.txt < /dev/null
  local got=$?
  if [ -n "${SS_CLI_DUMP:-}" ]; then
    { echo "== $* -> $got"; sed 's/^/out: /' out.txt; sed 's/^/err: /' err.txt; } >> "$SS_CLI_DUMP"
  fi
  local ok=1
  [ "$got" = "$code" ] || ok=0
  if [ -n "$line" ] && ! grep -qxF -- "$line" "$stream.txt"; then ok=0; fi
  if [ "$ok" = 0 ]; then
    failed=$((failed + 1))
    echo "FAIL: spreadsense $*: expected status $code and the $stream line: $line"
    echo "      got status $got; stderr:"
    sed 's/^/        /' err.txt | head -5
  fi
}

scene_usage="usage: spreadsense scene --preset NAME [--estimate]"
sim_usage="usage: spreadsense sim SCENE.json --out DIR [--threads N] [--quiet]"
worker_usage="usage: spreadsense worker --job FILE --out DIR [--threads N]"
analyze_usage="usage: spreadsense analyze STATE.data --scene SCENE.json --out DIR"
campaign_usage="usage: spreadsense campaign run FILE --db PATH [--workers N] [--executor local|slurm]"
calibrate_usage="usage: spreadsense calibrate FILE --db PATH [--workers N] [--json]"
serve_usage="usage: spreadsense serve [--db PATH] [--port 8080] [--bind 127.0.0.1] [--workers N]"
top_usage="usage: spreadsense <command> [options]"

# --- the binary's own dispatch
expect 2 err "$top_usage"
expect 0 err "$top_usage" --help
expect 2 err 'spreadsense: unknown command "frobnicate"' frobnicate

# --- scene: every refusal is the usage text
expect 0 out "" scene --preset spreading-smoke
expect 0 out "" scene --preset spreading-smoke --estimate
expect 0 out "" scene --estimate --preset nope --preset spreading-smoke
expect 2 err "$scene_usage" scene
expect 2 err "$scene_usage" scene --preset
expect 2 err "$scene_usage" scene --bogus
expect 2 err "$scene_usage" scene --help
expect 2 err "$scene_usage" scene spreading-smoke
expect 2 err "$scene_usage" scene --file s.json
expect 2 err "$scene_usage" scene --preset spreading-smoke --file s.json --estimate
expect 2 err 'spreadsense scene: scene: cannot open "scene.json": No such file or directory' scene --file scene.json --estimate

# --- sim: usage, or the --threads refusal naming the command
expect 2 err "$sim_usage" sim
expect 2 err "$sim_usage" sim s.json
expect 2 err "$sim_usage" sim s.json --out
expect 2 err "$sim_usage" sim s.json --out d --bogus
expect 2 err "$sim_usage" sim s.json t.json --out d
expect 2 err "$sim_usage" sim -s.json --out d
expect 2 err "$sim_usage" sim --help
expect 2 err 'spreadsense sim: --threads must be an integer in [1, 256], got "x"' sim s.json --out d --threads x
expect 2 err 'spreadsense sim: --threads must be an integer in [1, 256], got "0"' sim s.json --out d --threads 0
expect 2 err 'spreadsense sim: --threads must be an integer in [1, 256], got "257"' sim s.json --threads 257 --out d
expect 2 err "$sim_usage" sim s.json --bogus --threads x --out d
expect 2 err "" sim s.json --out d --threads 2 --quiet

# --- worker
expect 2 err "$worker_usage" worker
expect 2 err "$worker_usage" worker --job j.json
expect 2 err "$worker_usage" worker --job j.json --out d --bogus
expect 2 err "$worker_usage" worker j.json --out d
expect 2 err "$worker_usage" worker --job j.json --out d --threads
expect 2 err 'spreadsense worker: --threads must be an integer in [1, 256], got "999"' worker --job j.json --out d --threads 999
expect 2 err "" worker --job j.json --out d --threads 1

# --- analyze
expect 2 err "$analyze_usage" analyze
expect 2 err "$analyze_usage" analyze st.data --scene s.json
expect 2 err "$analyze_usage" analyze st.data --scene s.json --out d --bogus
expect 2 err "$analyze_usage" analyze st.data other.data --scene s.json --out d
expect 2 err "$analyze_usage" analyze st.data --scene s.json --out

# --- campaign
expect 2 err "$campaign_usage" campaign
expect 0 out "$campaign_usage" campaign --help
expect 0 out "$campaign_usage" campaign -h
expect 2 err 'spreadsense campaign: unknown subcommand "frobnicate"' campaign frobnicate --db empty.db
expect 2 err 'spreadsense campaign: unknown subcommand "--db"' campaign --db empty.db status
expect 2 err 'spreadsense campaign: --db PATH is required' campaign status
expect 2 err 'spreadsense campaign: unexpected argument "--db"' campaign status --db
expect 2 err 'spreadsense campaign status: no database at none.db' campaign status --db none.db
expect 0 out '[]' campaign status --db empty.db --json
expect 0 out '[]' campaign status --json --db none.db --db empty.db
expect 2 err 'spreadsense campaign: campaign ID must be a positive integer, got "abc"' campaign status --db empty.db abc
expect 2 err 'spreadsense campaign: campaign ID must be a positive integer, got "0"' campaign status --db empty.db 0
expect 2 err 'spreadsense campaign: campaign ID must be a positive integer, got "run"' campaign report --db empty.db run
expect 2 err 'spreadsense campaign: unexpected argument "-5"' campaign status --db empty.db -5
expect 2 err 'spreadsense campaign: unexpected argument "2"' campaign status --db empty.db 1 2
expect 2 err 'spreadsense campaign: unexpected argument "--bogus"' campaign status --db empty.db --bogus
expect 2 err 'spreadsense campaign: unexpected argument "--workers"' campaign status --db empty.db --workers 3
expect 2 err 'spreadsense campaign: unexpected argument "--help"' campaign status --help
expect 2 err 'spreadsense campaign: report needs a campaign ID' campaign report --db empty.db
expect 2 err 'spreadsense campaign: cancel needs a campaign ID' campaign cancel --db empty.db
expect 2 err "" campaign report --db empty.db 7
expect 2 err 'spreadsense campaign: run needs a campaign FILE' campaign run --db x.db
expect 2 err 'spreadsense campaign: --workers: must be an integer in [1, 1024], got "0"' campaign run c.json --db x.db --workers 0
expect 2 err 'spreadsense campaign: --workers: needs a value' campaign run c.json --db x.db --workers
expect 2 err 'spreadsense campaign: --executor: must be local or slurm, got "pbs"' campaign run c.json --db x.db --executor pbs
expect 2 err 'spreadsense campaign: --slurm-cpus: needs --executor slurm (the executor is local)' campaign run c.json --db x.db --slurm-cpus 4
expect 2 err 'spreadsense campaign: --slurm-option: needs --executor slurm (the executor is local)' campaign run c.json --db x.db --slurm-option --account=p
expect 2 err 'spreadsense campaign: unexpected argument "--help"' campaign run c.json --db x.db --help
expect 2 err 'spreadsense campaign: unexpected argument "d.json"' campaign run c.json d.json --db x.db
expect 2 err 'spreadsense campaign: unexpected argument "--bogus"' campaign run c.json --bogus --workers 0 --db x.db
expect 2 err 'spreadsense campaign run: c.json: FILE: cannot open "c.json": No such file or directory' campaign run c.json --db x.db

# --- calibrate
expect 2 err 'spreadsense calibrate: needs a calibration FILE or `show`' calibrate
expect 0 out "$calibrate_usage" calibrate --help
expect 2 err 'spreadsense calibrate: --db PATH is required' calibrate c.json
expect 2 err 'spreadsense calibrate: needs a calibration FILE' calibrate --db x.db
expect 2 err 'spreadsense calibrate: --workers must be an integer in [1, 1024], got "0"' calibrate c.json --db x.db --workers 0
expect 2 err 'spreadsense calibrate: unexpected argument "--workers"' calibrate c.json --db x.db --workers
expect 2 err 'spreadsense calibrate: unexpected argument "d.json"' calibrate c.json d.json --db x.db
expect 2 err 'spreadsense calibrate: unexpected argument "--help"' calibrate c.json --help
expect 2 err 'spreadsense calibrate: unexpected argument "--workers"' calibrate show --db empty.db --workers 2
expect 2 err 'spreadsense calibrate show: no database at none.db' calibrate show --db none.db
expect 2 err 'spreadsense calibrate: calibration ID must be a positive integer, got "abc"' calibrate show --db empty.db abc
expect 0 out "" calibrate show --db empty.db
expect 0 out '[]' calibrate show --db empty.db --json
expect 2 err 'spreadsense calibrate: c.json: FILE: cannot open "c.json": No such file or directory' calibrate c.json --db x.db

# --- serve (each refused before the store is opened)
expect 0 out "$serve_usage" serve --help
expect 0 out "$serve_usage" serve -h
expect 0 out "$serve_usage" serve --help --bogus
expect 2 err 'spreadsense serve: unexpected argument "--bogus"' serve --bogus --help
expect 2 err 'spreadsense serve: unexpected argument "--bogus"' serve --bogus
expect 2 err 'spreadsense serve: unexpected argument "extra"' serve extra
expect 2 err 'spreadsense serve: unexpected argument "--port"' serve --port
expect 2 err 'spreadsense serve: --port must be an integer in [0, 65535], got "x"' serve --port x
expect 2 err 'spreadsense serve: --port must be an integer in [0, 65535], got "70000"' serve --port 70000
expect 2 err 'spreadsense serve: --db must not be empty' serve --db ""
expect 2 err 'spreadsense serve: --workers: must be an integer in [1, 1024], got "0"' serve --workers 0
expect 2 err 'spreadsense serve: --executor: needs a value' serve --executor
expect 2 err 'spreadsense serve: --slurm-partition: needs --executor slurm (the executor is local)' serve --slurm-partition debug
expect 2 err 'spreadsense serve: the token must be 16 to 4096 printable characters without spaces' serve --token short
expect 2 err "" serve --bind 0.0.0.0 --port 0

echo "$((cases - failed)) of $cases command-line cases as expected"
[ "$failed" = 0 ]
