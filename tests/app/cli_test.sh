#!/usr/bin/env bash
# The command line: help everywhere, exit code 2 and a message naming the problem for bad input.
set -u
corrode=$1
fail=0
expect() {  # expect CODE PATTERN -- ARGS...
    local code=$1 pattern=$2; shift 3
    local out rc
    out=$("$corrode" "$@" 2>&1); rc=$?
    if [[ $rc -ne $code ]] || ! grep -qE -- "$pattern" <<<"$out"; then
        echo "FAIL: corrode $* -> rc $rc (want $code), output: $out"; fail=1
    else
        echo "ok: corrode $*"
    fi
}
expect 0 "subcommands:" -- --help
expect 0 "usage: corrode play" -- play --help
expect 0 "usage: corrode run" -- run --help
expect 0 "showcase" -- list
expect 2 "unknown subcommand 'bogus'" -- bogus
expect 2 "unknown option '--nope'" -- run --nope
expect 2 "--frames expects an integer" -- run --frames -3
expect 2 "--size expects WIDTHxHEIGHT" -- run --size 12by5
expect 2 "needs a value" -- run --scene
expect 2 "unknown scene 'atlantis'" -- run --scene atlantis --render-every 0
exit $fail
