#!/usr/bin/env bash
# Checkpoint + --resume gives the same stats.jsonl as an uninterrupted run (timings aside), and
# the same scene gives the same stats on 1 and 2 threads.
set -u
corrode=$1
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
strip() { sed 's/,"timings_ms":{[^}]*}//' "$1"; }
same() {  # same WHAT A B
    if diff <(strip "$2") <(strip "$3") > "$tmp/diff"; then echo "ok: $1"; else echo "FAIL: $1"; head -c 600 "$tmp/diff"; fail=1; fi
}
run() { "$corrode" run --no-progress --render-every 0 "$@" > /dev/null || { echo "FAIL: corrode run $* -> $?"; fail=1; }; }
coarse=(--set solids[0].resolution=32 --set solids[1].resolution=24)

# While the torus falls freely (no contact yet), with the default settings.
run "${coarse[@]}" --frames 12 --out "$tmp/a"
run "${coarse[@]}" --frames 6 --checkpoint-every 3 --out "$tmp/b"
[[ -s "$tmp/b/checkpoints/frame_00002.ckpt" && -s "$tmp/b/checkpoints/frame_00005.ckpt" ]] || { echo "FAIL: checkpoints"; fail=1; }
run --resume "$tmp/b/checkpoints/frame_00002.ckpt" --frames 12 --out "$tmp/b"
same "resume in free fall (default settings)" "$tmp/a/stats.jsonl" "$tmp/b/stats.jsonl"
# On the ground, in contact, and resumed into a fresh folder. Warm-start impulses are not in the
# checkpoint (World does not expose them), so this case runs with warm starting off.
cold=("${coarse[@]}" --set rigid.warm_starting=false)
run "${cold[@]}" --frames 40 --out "$tmp/c"
run "${cold[@]}" --frames 25 --checkpoint-every 25 --out "$tmp/d"
run --resume "$tmp/d/checkpoints/frame_00024.ckpt" --frames 40 --out "$tmp/e"
[[ $(wc -l < "$tmp/e/stats.jsonl") -eq 15 ]] || { echo "FAIL: a fresh folder gets the frames after the checkpoint only"; fail=1; }
same "resume in contact (fresh folder)" <(tail -n 15 "$tmp/c/stats.jsonl") "$tmp/e/stats.jsonl"
out=$("$corrode" run --resume "$tmp/d/checkpoints/frame_00024.ckpt" --frames 20 --out "$tmp/f" 2>&1); rc=$?
[[ $rc -eq 2 ]] && grep -q "must be larger" <<<"$out" || { echo "FAIL: --frames below the checkpoint: $rc $out"; fail=1; }
out=$("$corrode" run --resume "$tmp/d/checkpoints/frame_00024.ckpt" --fps 60 --frames 30 --out "$tmp/f" 2>&1); rc=$?
[[ $rc -eq 2 ]] && grep -q "keeps its fps" <<<"$out" || { echo "FAIL: --fps on resume: $rc $out"; fail=1; }

# Threads: 1 and 2 give the same stats, bit for bit.
run "${coarse[@]}" --frames 40 --threads 1 --out "$tmp/t1"
run "${coarse[@]}" --frames 40 --threads 2 --out "$tmp/t2"
same "1 vs 2 threads" "$tmp/t1/stats.jsonl" "$tmp/t2/stats.jsonl"
run "${coarse[@]}" --frames 40 --threads 2 --out "$tmp/t3"
same "two runs with 2 threads" "$tmp/t2/stats.jsonl" "$tmp/t3/stats.jsonl"
exit $fail
