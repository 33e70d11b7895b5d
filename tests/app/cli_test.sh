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
# The CLI11 layer (issue 22): every subcommand's help, flags take no value, typed ranges on
# every numeric option, the missing value named.
expect 0 "usage: corrode list" -- list --help
expect 0 "--set KEY.PATH=VALUE" -- run --help
expect 2 "unexpected argument 'x'" -- list x
expect 2 "unexpected argument 'stray'" -- run stray
expect 2 "flag '--headless' takes no value" -- play --headless=1
expect 2 "--threads expects an integer in \\[1, 64\\], got '0'" -- run --threads=0
expect 2 "--fps expects a number in \\[0.01, 10000\\], got 'fast'" -- run --fps fast
expect 2 "--frames expects an integer in \\[0, 100000000\\], got '1.5'" -- play --frames 1.5
expect 2 "--size expects WIDTHxHEIGHT with sides in \\[1, 8192\\], got '0x3'" -- play --size 0x3
expect 2 "option '--probe' needs a value" -- run --probe
expect 2 "unknown option '--nope'" -- play --nope=1
exit $fail
