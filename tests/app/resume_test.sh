#!/usr/bin/env bash
# Checkpoint + --resume gives the same stats.jsonl as an uninterrupted run (timings aside), in
# every case: in free fall, bodies resting on the ground (warm-started contacts), acid balls in
# flight, right after a split, while a pour runs. And the same scene gives the same stats on 1
# and 2 threads.
#   resume_test.sh CORRODE SCENE   (SCENE: tests/app/scenes/resume_split.json)
set -u
corrode=$1
scene=$2
fail=0
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
strip() { sed 's/,"timings_ms":{[^}]*}//' "$1"; }
same() {  # same WHAT A B
    if diff <(strip "$2") <(strip "$3") > "$tmp/diff"; then echo "ok: $1"; else echo "FAIL: $1"; head -c 600 "$tmp/diff"; fail=1; fi
}
run() { "$corrode" run --no-progress --render-every 0 "$@" > /dev/null || { echo "FAIL: corrode run $* -> $?"; fail=1; }; }
ckpt() { printf '%s/checkpoints/frame_%05d.ckpt' "$1" "$2"; }
# stats.jsonl line of frame F (frames start at 0).
line() { sed -n "$(($2 + 1))p" "$1"; }
field() { sed -n "s/.*\"$1\":\([^,}]*\).*/\1/p"; }
nonzero() { [[ ! $1 =~ ^-?0(\.0*)?$ ]]; }
coarse=(--scene showcase --set solids[0].resolution=32 --set solids[1].resolution=24)

# The showcase while the torus falls freely, then on the ground (contacts, warm starting on).
run "${coarse[@]}" --frames 40 --out "$tmp/a"
run "${coarse[@]}" --frames 6 --checkpoint-every 3 --out "$tmp/b"
[[ -s $(ckpt "$tmp/b" 2) && -s $(ckpt "$tmp/b" 5) ]] || { echo "FAIL: checkpoints"; fail=1; }
run --resume "$(ckpt "$tmp/b" 2)" --frames 12 --out "$tmp/b"
same "resume in free fall, same folder" <(head -n 12 "$tmp/a/stats.jsonl") "$tmp/b/stats.jsonl"
run "${coarse[@]}" --frames 25 --checkpoint-every 25 --out "$tmp/d"
run --resume "$(ckpt "$tmp/d" 24)" --frames 40 --out "$tmp/e"
[[ $(wc -l < "$tmp/e/stats.jsonl") -eq 15 ]] || { echo "FAIL: a fresh folder gets the frames after the checkpoint only"; fail=1; }
same "resume in contact (fresh folder, warm starting on)" <(tail -n 15 "$tmp/a/stats.jsonl") "$tmp/e/stats.jsonl"
out=$("$corrode" run --resume "$(ckpt "$tmp/d" 24)" --frames 20 --out "$tmp/f" 2>&1); rc=$?
[[ $rc -eq 2 ]] && grep -q "must be larger" <<<"$out" || { echo "FAIL: --frames below the checkpoint: $rc $out"; fail=1; }
out=$("$corrode" run --resume "$(ckpt "$tmp/d" 24)" --fps 60 --frames 30 --out "$tmp/f" 2>&1); rc=$?
[[ $rc -eq 2 ]] && grep -q "keeps its fps" <<<"$out" || { echo "FAIL: --fps on resume: $rc $out"; fail=1; }
printf 'corrode-replay 1\n0.1 0 1 2 0 0 -1 8 0.03 0.02\n' > "$tmp/shots.replay"
out=$("$corrode" run --resume "$(ckpt "$tmp/d" 24)" --replay "$tmp/shots.replay" --frames 30 --out "$tmp/f" 2>&1); rc=$?
[[ $rc -eq 2 ]] && grep -q "cannot be combined with --resume" <<<"$out" || { echo "FAIL: --replay on resume: $rc $out"; fail=1; }

# The split scene: a pour cuts a post's neck (the end falls to the ground), four acid balls fly
# at a crate resting on the ground. A checkpoint after every frame; resumes from several.
frames=60
run --scene "$scene" --frames $frames --checkpoint-every 1 --out "$tmp/s"
run --scene "$scene" --frames $frames --threads 2 --out "$tmp/s0"
same "writing checkpoints does not change the run" "$tmp/s0/stats.jsonl" "$tmp/s/stats.jsonl"
split=-1 flying=-1 flyingAfter=-1
for ((f = 0; f < frames; ++f)); do
    l=$(line "$tmp/s/stats.jsonl" $f)
    [[ $split -lt 0 ]] && nonzero "$(field pieces_created <<<"$l")" && split=$f
    if nonzero "$(field acid_in_flight <<<"$l")"; then
        [[ $flying -lt 0 ]] && flying=$f
        [[ $split -ge 0 && $f -gt $((split + 1)) && $flyingAfter -lt 0 ]] && flyingAfter=$f
    fi
done
echo "split after frame $split; balls in flight after frames $flying and $flyingAfter"
[[ $split -ge 0 && $split -lt $((frames - 3)) ]] || { echo "FAIL: the post should split before frame $((frames - 3))"; fail=1; }
[[ $flying -ge 0 && $flyingAfter -ge 0 ]] || { echo "FAIL: balls should be in flight before and after the split"; fail=1; }
nonzero "$(line "$tmp/s/stats.jsonl" 0 | field acid_poured)" || { echo "FAIL: the pour should run from the first frame"; fail=1; }
nonzero "$(line "$tmp/s/stats.jsonl" $((frames - 1)) | field projectile_hits)" ||
    grep -q '"projectile_hits":[1-9]' "$tmp/s/stats.jsonl" || { echo "FAIL: the balls should land"; fail=1; }
for k in $flying $((split - 1)) $split $((split + 1)) $flyingAfter; do
    [[ $k -ge 0 && $k -lt $((frames - 1)) ]] || continue
    run --resume "$(ckpt "$tmp/s" $k)" --frames $frames --out "$tmp/r$k"
    same "resume after frame $k" <(tail -n +$((k + 2)) "$tmp/s/stats.jsonl") "$tmp/r$k/stats.jsonl"
done

# Threads: 1 and 2 give the same stats, bit for bit.
run "${coarse[@]}" --frames 40 --threads 1 --out "$tmp/t1"
run "${coarse[@]}" --frames 40 --threads 2 --out "$tmp/t2"
same "1 vs 2 threads" "$tmp/t1/stats.jsonl" "$tmp/t2/stats.jsonl"
run "${coarse[@]}" --frames 40 --threads 2 --out "$tmp/t3"
same "two runs with 2 threads" "$tmp/t2/stats.jsonl" "$tmp/t3/stats.jsonl"
run --scene "$scene" --frames $frames --threads 1 --out "$tmp/s1"
same "1 vs 2 threads (pour, split, shots)" "$tmp/s1/stats.jsonl" "$tmp/s0/stats.jsonl"
exit $fail
