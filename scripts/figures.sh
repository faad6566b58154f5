#!/usr/bin/env bash
# The README's tables of measured figures, measured afresh by the release
# binary and printed as Markdown, each block between markers:
#
#   <!-- BEGIN figures:NAME -->
#   *`scripts/figures.sh --only NAME` (what ran), DATE UTC, CORES (CPU), load (1 min) A → B*
#   ...
#   <!-- END figures:NAME -->
#
#   scripts/figures.sh                      # every block, to stdout
#   scripts/figures.sh --only noise,solver  # these blocks only
#   scripts/figures.sh --write README.md    # replace the blocks in the file
#
# Blocks: table1 (`mintime learn`, paper and exact learner), noise (both
# learners under measurement noise), solver (`mintime solve`, Newton against
# the paper's gains), filespeed (the acrobot from its model file against the
# compiled one, criterion). With --write FILE only the blocks whose markers are in
# FILE are measured and replaced there; everything outside them is left
# byte for byte. Nothing is hard-coded but the paper's own figures (its
# learned time 7.5930 s and its 4-decimal optimum), which the tables compare
# against. Progress and the run time go to stderr.
set -euo pipefail

BLOCKS=(table1 noise models files filespeed solver bench suite)

usage() {
    cat <<EOF
usage: scripts/figures.sh [--only NAME[,NAME...]] [--write FILE]
  blocks: ${BLOCKS[*]}
  --only   measure only these blocks (default: all)
  --write  replace the blocks marked in FILE (<!-- BEGIN figures:NAME -->
           ... <!-- END figures:NAME -->) instead of printing to stdout
EOF
}

orig_pwd=$PWD
only=""
write=""
while [ $# -gt 0 ]; do
    case $1 in
    --only) [ $# -ge 2 ] || { usage >&2; exit 2; }; only=$2; shift 2 ;;
    --only=*) only=${1#--only=}; shift ;;
    --write) [ $# -ge 2 ] || { usage >&2; exit 2; }; write=$2; shift 2 ;;
    --write=*) write=${1#--write=}; shift ;;
    -h | --help) usage; exit 0 ;;
    *) echo "figures.sh: unknown argument '$1'" >&2; usage >&2; exit 2 ;;
    esac
done

chosen=()
if [ -n "$only" ]; then
    IFS=, read -r -a chosen <<<"$only"
    for name in "${chosen[@]}"; do
        if [[ " ${BLOCKS[*]} " != *" $name "* ]]; then
            echo "figures.sh: unknown block '$name' (known: ${BLOCKS[*]})" >&2
            exit 2
        fi
    done
else
    chosen=("${BLOCKS[@]}")
fi

if [ -n "$write" ]; then
    case $write in /*) ;; *) write=$orig_pwd/$write ;; esac
    [ -f "$write" ] || { echo "figures.sh: --write: no such file: $write" >&2; exit 2; }
fi

cd "$(dirname "${BASH_SOURCE[0]}")/.."

tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# --- markers -------------------------------------------------------------------

# The marker lines of FILE, checked: every BEGIN has its END, in order, no
# block twice, none nested. Prints the names of the blocks FILE holds.
marked_blocks() {
    python3 - "$1" <<'EOF'
import re, sys
path = sys.argv[1]
text = open(path, encoding="utf-8", errors="surrogateescape", newline="").read()
marker = re.compile(r"^<!-- (BEGIN|END) figures:([A-Za-z0-9_-]+) -->$")
open_name, open_line, seen = None, 0, []
for number, line in enumerate(text.splitlines(), 1):
    m = marker.match(line.strip())
    if not m:
        continue
    kind, name = m.groups()
    if kind == "BEGIN":
        if open_name is not None:
            sys.exit(f"figures.sh: {path}:{number}: BEGIN figures:{name} inside "
                     f"figures:{open_name} (line {open_line}), which has no END")
        if name in seen:
            sys.exit(f"figures.sh: {path}:{number}: figures:{name} appears twice")
        open_name, open_line = name, number
    else:
        if open_name != name:
            sys.exit(f"figures.sh: {path}:{number}: END figures:{name} without its BEGIN")
        seen.append(name)
        open_name = None
if open_name is not None:
    sys.exit(f"figures.sh: {path}:{open_line}: BEGIN figures:{open_name} has no "
             f"END (expected a line '<!-- END figures:{open_name} -->')")
print("\n".join(seen))
EOF
}

# splice FILE DIR NAME...: replaces each block NAME (BEGIN line to END line)
# with DIR/NAME.md, in the file's own line endings; the rest stays as it is.
splice() {
    python3 - "$@" <<'EOF'
import os, re, shutil, sys, tempfile
path, folder, names = sys.argv[1], sys.argv[2], sys.argv[3:]
text = open(path, encoding="utf-8", errors="surrogateescape", newline="").read()
lines = text.splitlines(keepends=True)
marker = re.compile(r"^<!-- (BEGIN|END) figures:([A-Za-z0-9_-]+) -->$")
out, i = [], 0
while i < len(lines):
    m = marker.match(lines[i].strip())
    if m and m.group(1) == "BEGIN" and m.group(2) in names:
        name = m.group(2)
        j = i
        while not ((e := marker.match(lines[j].strip())) and e.groups() == ("END", name)):
            j += 1
        body = lines[i]
        eol = body[len(body.rstrip("\r\n")):] or "\n"
        new = open(os.path.join(folder, name + ".md"), encoding="utf-8").read()
        new_lines = new.rstrip("\n").split("\n")
        end_eol = lines[j][len(lines[j].rstrip("\r\n")):]
        out.extend(l + eol for l in new_lines[:-1])
        out.append(new_lines[-1] + end_eol)
        i = j + 1
    else:
        out.append(lines[i])
        i += 1
fd, tmp = tempfile.mkstemp(dir=os.path.dirname(os.path.abspath(path)), prefix=".figures.")
with os.fdopen(fd, "w", encoding="utf-8", errors="surrogateescape", newline="") as f:
    f.write("".join(out))
shutil.copymode(path, tmp)
os.replace(tmp, path)
EOF
}

# --- the machine -----------------------------------------------------------------

load1() {
    if [ -r /proc/loadavg ]; then cut -d' ' -f1 /proc/loadavg; else echo "?"; fi
}

machine() {
    local cores model=""
    cores=$(nproc 2>/dev/null || getconf _NPROCESSORS_ONLN 2>/dev/null || echo "?")
    if [ -r /proc/cpuinfo ]; then
        model=$(grep -m1 -E '^(model name|Hardware|cpu model)[[:space:]]*:' /proc/cpuinfo |
            cut -d: -f2- | tr -s '[:space:]' ' ' | sed 's/^ //; s/ $//') || true
    fi
    [ -n "$model" ] || model=$(uname -m)
    # No Markdown emphasis from the CPU's name.
    model=${model//\*/\\*}
    model=${model//_/\\_}
    printf '%s cores (%s)' "$cores" "$model"
}

# stamp NAME WHAT DATE LOAD_BEFORE: the block's first line.
stamp() {
    # shellcheck disable=SC2016 # the backticks are Markdown
    printf '*`scripts/figures.sh --only %s` (%s), %s, %s, load (1 min) %s → %s*\n' \
        "$1" "$2" "$3" "$MACHINE" "$4" "$(load1)"
}

now() { date -u '+%Y-%m-%d %H:%M UTC'; }

# --- blocks ----------------------------------------------------------------------
# Each prints its Markdown (without the markers) on stdout.

PLANT=(--param m1=1.4 --param m2=1.4)

# The main job: `mintime learn` (paper learner) from its summary line through
# Table 1, and `mintime learn --learner exact`: its summary and the rows of
# EXACT_ROWS.
EXACT_ROWS=("learned minimum time" "error of the learned time" "learned schedule on the plant")
block_table1() {
    local date load0
    date=$(now)
    load0=$(load1)
    "$BIN" learn >"$tmp/learn-paper.txt"
    "$BIN" learn --learner exact >"$tmp/learn-exact.txt"
    local rows
    rows=$(printf '%s\n' "${EXACT_ROWS[@]}")
    # shellcheck disable=SC2016 # the backticks are Markdown
    stamp table1 '`mintime learn`, `mintime learn --learner exact`' "$date" "$load0"
    python3 - "$tmp/learn-paper.txt" "$tmp/learn-exact.txt" "$rows" <<'EOF'
import sys
paper = open(sys.argv[1], encoding="utf-8").read().splitlines()
exact = open(sys.argv[2], encoding="utf-8").read().splitlines()
rows = sys.argv[3].splitlines()

def summary(lines, learner):
    starts = [i for i, l in enumerate(lines) if l.startswith(f"{learner} learner: ")]
    if not starts or not any(l.startswith("Table 1") for l in lines[starts[0]:]):
        sys.exit(f"figures.sh: `mintime learn` ({learner}): no summary and Table 1 in its output")
    return lines[starts[0]:]

p = summary(paper, "paper")
while p and not p[-1].strip():
    p.pop()
e = summary(exact, "exact")
kept = e[:2] + [l for l in e[2:] if any(l.startswith(r) for r in rows)]
if len(kept) != 2 + len(rows):
    sys.exit("figures.sh: `mintime learn --learner exact`: rows missing from Table 1")
print("\n```text")
print("\n".join(p))
print("```\n\n```text")
print("\n".join(kept))
print("```")
EOF
}

# Measurement noise: both learners for every σ of SIGMAS, and the final
# schedule's terminal error on the noise-free plant.
SIGMAS=(0 1e-5 1e-4 1e-3 1e-2)
EXACT_TRIALS=30
PAPER_TRIALS=1500
block_noise() {
    local date load0 i sigma learner trials schedule
    date=$(now)
    load0=$(load1)
    for i in "${!SIGMAS[@]}"; do
        sigma=${SIGMAS[$i]}
        for learner in exact paper; do
            trials=()
            if [ "$sigma" != 0 ]; then
                if [ "$learner" = exact ]; then
                    trials=(--trials "$EXACT_TRIALS")
                else
                    trials=(--trials "$PAPER_TRIALS")
                fi
            fi
            "$BIN" learn --learner "$learner" --noise "$sigma" "${trials[@]}" --json \
                >"$tmp/noise-$learner-$i.json"
            # The final schedule re-run without noise.
            schedule=$(python3 -c 'import json, sys
print(",".join(repr(x) for x in json.load(open(sys.argv[1]))["intervals"]))' \
                "$tmp/noise-$learner-$i.json")
            "$BIN" simulate "${PLANT[@]}" --schedule="$schedule" --json \
                >"$tmp/noise-$learner-$i.sim.json"
        done
    done
    stamp noise "\`mintime learn --learner exact|paper --noise σ --json\`, the final schedule by \`mintime simulate --json\`" "$date" "$load0"
    python3 - "$tmp" "${SIGMAS[@]}" <<'EOF'
import json, math, os, re, statistics, sys, textwrap
folder, sigmas = sys.argv[1], sys.argv[2:]


def wrap(text):
    """Wrapped at 76 columns like the README; `σ > 0` never split (a line
    starting with `>` would be a quote)."""
    glued = re.sub(r"(\S+) ([<=>]) (\S+)", "\\1\u00a0\\2\u00a0\\3", text)
    filled = textwrap.fill(glued, 76, break_long_words=False, break_on_hyphens=False)
    return filled.replace("\u00a0", " ")
PAPER_TF = 7.5930  # the paper's learned minimum time (its Table 1)
MINUS = "\u2212"

def e2(x):
    """2 significant digits, e-notation, README style: 1.1e-5, −3.6e-5."""
    if x == 0:
        return "0"
    m, e = f"{abs(x):.1e}".split("e")
    return (MINUS if x < 0 else "") + f"{m}e{int(e)}"

def f2(x):
    """2 significant digits, fixed point when not tiny: 0.010, 0.0063, 6.5, 120."""
    if x == 0:
        return "0"
    if abs(x) < 1e-4:
        return e2(x)
    r = float(f"{abs(x):.1e}")  # rounded first: 0.00996 is 0.010
    d = 1 - math.floor(math.log10(r))
    return (MINUS if x < 0 else "") + f"{r:.{max(d, 0)}f}"

def signed(s, x):
    return s if x < 0 or x == 0 else "+" + s

def pct(x, fmt):
    return signed(fmt(x), x) + " %"

def l1(sim):
    return sum(abs(a - b) for a, b in zip(sim["terminal_state"], sim["target_state"]))

def load(learner, i):
    base = os.path.join(folder, f"noise-{learner}-{i}")
    return json.load(open(base + ".json")), json.load(open(base + ".sim.json"))

def noise_free(run, sim, sigma):
    # σ = 0: the last trial was itself noise-free and ran the final schedule
    # when the learner converged without a further update.
    last = run["history"][-1] if run["history"] else None
    if float(sigma) == 0 and run["converged"] and last and not last["updated"]:
        return run["terminal_error_l1"], True
    return l1(sim), False

print()
print("| σ | exact: trials | exact: tf error vs true optimum | exact: terminal error "
      "| paper: trials | paper: tf vs 7.5930 | paper: terminal error |")
print("| --- | --- | --- | --- | --- | --- | --- |")
ratios = {"exact": [], "paper": [], "tf": []}
floor = {}
for i, sigma in enumerate(sigmas):
    s = float(sigma)
    ex, exsim = load("exact", i)
    pa, pasim = load("paper", i)
    ex_err, ex_own = noise_free(ex, exsim, sigma)
    pa_err, pa_own = noise_free(pa, pasim, sigma)
    if not (ex_own and pa_own):  # one method per row
        ex_err, pa_err, ex_own, pa_own = l1(exsim), l1(pasim), False, False
    if s == 0:
        floor = {"exact": (l1(exsim), ex_own), "paper": (l1(pasim), pa_own)}
    ex_tf = 100 * (ex["learned_tf"] - ex["true_tf"]) / ex["true_tf"]
    pa_tf = 100 * (pa["learned_tf"] - PAPER_TF) / PAPER_TF
    print(f"| {sigma} | {ex['trials']} | {pct(ex_tf, e2)} | {e2(ex_err)} "
          f"| {pa['trials']} | {pct(pa_tf, f2)} | {e2(pa_err)} |")
    if s > 0:
        ratios["exact"].append(ex_err / s)
        ratios["paper"].append(pa_err / s)
        ratios["tf"].append(abs(ex_tf) / s)

if ratios["tf"]:
    med = {k: statistics.median(v) for k, v in ratios.items()}
    spread = max((max(v) / min(v) for v in ratios.values() if min(v) > 0), default=1)
    rng = {k: f"{f2(min(v))}–{f2(max(v))}" for k, v in ratios.items()}
    lead = ("Both errors grow linearly with σ" if spread <= 3
            else "The errors do not grow in proportion to σ throughout")
    prose = (f"{lead}: about {f2(med['exact'])} σ (exact) and {f2(med['paper'])} σ "
             f"(paper) in terminal error, and {f2(med['tf'])} σ % in the exact "
             f"learner's tf (median ratios over σ > 0; ranges {rng['exact']} σ, "
             f"{rng['paper']} σ and {rng['tf']} σ %). ")
else:
    prose = ""
print()
own = [k for k in ("exact", "paper") if floor.get(k, (0, False))[1]]
text = "Terminal error (1-norm)"
if own:
    text += (" at σ = 0: the learner's own last trial (noise-free, of the final "
             "schedule); at σ > 0")
text += ": the final schedule re-run without noise by `mintime simulate`"
if own:
    text += (", whose integrator alone gives " +
             " and ".join(f"{e2(floor[k][0])} ({k})" for k in own) +
             " on the σ = 0 schedules")
print(wrap(prose + text + "."))
EOF
}

# Every registered model's default experiment (`mintime models --json` lists
# them): both learners, no noise, the paper's period.
block_models() {
    local date load0 model learner
    date=$(now)
    load0=$(load1)
    "$BIN" models --json >"$tmp/models.json"
    for model in $(python3 -c 'import json, sys
print(" ".join(m["model"] for m in json.load(open(sys.argv[1]))["models"]))' "$tmp/models.json"); do
        for learner in exact paper; do
            "$BIN" learn --model "$model" --learner "$learner" --json >"$tmp/models-$model-$learner.json"
        done
    done
    stamp models '`mintime models --json`, `mintime learn --model M --learner exact|paper --json`' "$date" "$load0"
    python3 - "$tmp" <<'EOF'
import json, os, sys
folder = sys.argv[1]
MINUS = "\u2212"

def e2(x):
    """2 significant digits, e-notation, README style: 1.1e-5, −3.6e-5."""
    if x == 0:
        return "0"
    m, e = f"{abs(x):.1e}".split("e")
    return (MINUS if x < 0 else "") + f"{m}e{int(e)}"

def pct(x):
    if abs(x) >= 1e-2:
        return ("+" if x > 0 else MINUS if x < 0 else "") + f"{abs(x):.2f} %"
    return ("+" if x > 0 else "") + e2(x) + " %"

def num(x):
    return f"{x:g}"

models = json.load(open(os.path.join(folder, "models.json")))["models"]
print()
print("| model | plant (model's value → plant's) | exact: trials | exact: tf vs the plant's optimum "
      "| exact: terminal error | paper: trials | paper: tf vs the plant's optimum | paper: optimality |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for m in models:
    name = m["model"]
    default = {p["name"]: p["default"] for p in m["params"]}
    mismatch = ", ".join(f"`{k}` {num(default[k])} → {num(v)}" for k, v in m["plant_mismatch"].items())
    ex = json.load(open(os.path.join(folder, f"models-{name}-exact.json")))
    pa = json.load(open(os.path.join(folder, f"models-{name}-paper.json")))
    for run, learner in ((ex, "exact"), (pa, "paper")):
        if not run["converged"]:
            sys.exit(f"figures.sh: `mintime learn --model {name} --learner {learner}` did not converge")
    print(f"| `{name}` | {mismatch} | {ex['trials']} | {pct(ex['percent_error'])} "
          f"| {e2(ex['terminal_error'])} | {pa['trials']} | {pct(pa['percent_error'])} "
          f"| {pa['optimality']} |")
EOF
}

# The models that exist only as files: the verified solve of the model, and
# the exact learner on the file's default experiment against the plant's own
# optimum.
block_files() {
    local date load0 file name
    date=$(now)
    load0=$(load1)
    for file in models/furuta.toml models/two-mass-drive.toml models/van-der-pol.toml; do
        name=$(basename "$file" .toml)
        "$BIN" solve --model-file "$file" --json >"$tmp/files-$name-solve.json"
        "$BIN" learn --model-file "$file" --learner exact --json >"$tmp/files-$name-learn.json"
    done
    stamp files '`mintime solve --model-file F --json`, `mintime learn --model-file F --learner exact --json`' "$date" "$load0"
    python3 - "$tmp" <<'EOF'
import json, os, sys
folder = sys.argv[1]
MINUS = "\u2212"

def e2(x):
    if x == 0:
        return "0"
    m, e = f"{abs(x):.1e}".split("e")
    return (MINUS if x < 0 else "") + f"{m}e{int(e)}"

print()
print("| file | model: tf* (s) | intervals | Pontryagin | plant's optimum (s) | exact: trials "
      "| exact: tf vs the plant's optimum | exact: terminal error |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
for name in ("furuta", "two-mass-drive", "van-der-pol"):
    solve = json.load(open(os.path.join(folder, f"files-{name}-solve.json")))
    learn = json.load(open(os.path.join(folder, f"files-{name}-learn.json")))
    if not solve["pmp"]["verified"]:
        sys.exit(f"figures.sh: models/{name}.toml: the solve is not verified")
    if not learn["converged"]:
        sys.exit(f"figures.sh: models/{name}.toml: the exact learner did not converge")
    print(f"| `models/{name}.toml` | {solve['tf']:.6f} | {len(solve['intervals'])} | verified "
          f"| {learn['true_tf']:.6f} | {learn['trials']} | {e2(learn['percent_error'])} % "
          f"| {e2(learn['terminal_error'])} |")
EOF
}

# The acrobot from models/acrobot.toml against the compiled acrobot
# (modelfile/benches/file_vs_compiled.rs): FILESPEED_ROUNDS rounds of the
# criterion bench, each timing the compiled model then the file; the table
# gives the median over the rounds of each one's criterion median, and the
# ratio's range over the rounds (a shared machine's load moves between them).
FILESPEED_ROUNDS=${FILESPEED_ROUNDS:-3}
block_filespeed() {
    local date load0 round dir bench label
    date=$(now)
    load0=$(load1)
    dir=${CARGO_TARGET_DIR:-target}/criterion/acrobot_file_vs_compiled
    for round in $(seq 1 "$FILESPEED_ROUNDS"); do
        cargo bench -p mintime-modelfile --bench file_vs_compiled >&2
        for bench in default_cold_solve exact_learner_update; do
            for label in compiled file; do
                cp "$dir/${bench}_$label/new/estimates.json" "$tmp/filespeed-$round-$bench-$label.json"
            done
        done
    done
    stamp filespeed "\`cargo bench -p mintime-modelfile --bench file_vs_compiled\`, $FILESPEED_ROUNDS rounds" "$date" "$load0"
    python3 - "$tmp" "$FILESPEED_ROUNDS" <<'EOF'
import json, os, statistics, sys
folder, rounds = sys.argv[1], int(sys.argv[2])

def median_ms(r, bench, label):
    d = json.load(open(os.path.join(folder, f"filespeed-{r}-{bench}-{label}.json")))
    return d["median"]["point_estimate"] / 1e6

print()
print("| | compiled (ms) | file (ms) | file ÷ compiled | ÷ over the rounds |")
print("| --- | --- | --- | --- | --- |")
for bench, what in (("default_cold_solve", "default cold solve"),
                    ("exact_learner_update", "one exact-learner update (identify, re-solve)")):
    c = [median_ms(r, bench, "compiled") for r in range(1, rounds + 1)]
    f = [median_ms(r, bench, "file") for r in range(1, rounds + 1)]
    ratios = [b / a for a, b in zip(c, f)]
    print(f"| {what} | {statistics.median(c):.2f} | {statistics.median(f):.2f} "
          f"| {statistics.median(f) / statistics.median(c):.1f} "
          f"| {min(ratios):.1f}–{max(ratios):.1f} |")
EOF
}

# The solver on the actual plant from the paper's guess: default (Newton)
# against --gains paper, SOLVE_RUNS runs each (the wall time is their median).
BENCH_REPEATS=${BENCH_REPEATS:-5}
SOLVE_RUNS=5
block_solver() {
    local date load0 gains run
    date=$(now)
    load0=$(load1)
    for gains in default paper; do
        for run in $(seq 1 "$SOLVE_RUNS"); do
            "$BIN" solve "${PLANT[@]}" --gains "$gains" --json >"$tmp/solve-$gains-$run.json"
        done
    done
    stamp solver "\`mintime solve --param m1=1.4 --param m2=1.4 [--gains paper] --json\`, $SOLVE_RUNS runs each" "$date" "$load0"
    python3 - "$tmp" "$SOLVE_RUNS" <<'EOF'
import json, math, os, re, statistics, sys, textwrap
folder, runs = sys.argv[1], int(sys.argv[2])


def wrap(text):
    """Wrapped at 76 columns like the README; `σ > 0` never split (a line
    starting with `>` would be a quote)."""
    glued = re.sub(r"(\S+) ([<=>]) (\S+)", "\\1\u00a0\\2\u00a0\\3", text)
    filled = textwrap.fill(glued, 76, break_long_words=False, break_on_hyphens=False)
    return filled.replace("\u00a0", " ")
# The paper's true optimum of the actual plant, to its 4 decimals.
PAPER_OPTIMUM = [-0.4093, 0.9676, -0.9648, 1.0291, -1.0267, 1.2080, -1.3748, 0.5709]

def e2(x):
    if x == 0:
        return "0"
    m, e = f"{x:.1e}".split("e")
    return f"{m}e{int(e)}"

def up2(x):
    """Rounded up to 2 significant digits (for 'within')."""
    if x == 0:
        return "0"
    q = 10 ** (math.floor(math.log10(x)) - 1)
    return e2(math.ceil(x / q - 1e-9) * q)

def seconds(times):
    """Median [min–max], in ms (3 significant digits) or, from 1 s, in s."""
    median = statistics.median(times)
    if median >= 1:
        f, unit = (lambda t: f"{t:.2f}"), "s"
    else:
        d = max(0, 2 - math.floor(math.log10(1000 * median))) if median > 0 else 0
        f, unit = (lambda t: f"{1000 * t:.{d}f}"), "ms"
    return f"{f(median)} {unit} [{f(min(times))}–{f(max(times))}]"

cols, deviation = [], []
for gains in ("default", "paper"):
    r = [json.load(open(os.path.join(folder, f"solve-{gains}-{k}.json")))
         for k in range(1, runs + 1)]
    first = r[0]
    if any(x["tf"] != first["tf"] or x["iterations"] != first["iterations"] for x in r):
        sys.exit(f"figures.sh: `mintime solve --gains {gains}` differs between runs")
    p = first["pmp"]
    offsets = [iv["crossing_offset"] for iv in p["intervals"]
               if iv.get("crossing_offset") is not None]
    n = p.get("restarts", 0)
    pmp = ("verified" if p["verified"] else "NOT verified") + \
        f" (max \\|H\\| {e2(p['hamiltonian_max'])}" + \
        (f", crossings within {up2(max(offsets))} s" if offsets else "") + \
        f"), {n} restart{'' if n == 1 else 's'}"
    cols.append({
        "status": f"{first['status']}, {len(first['intervals'])}",
        "tf": f"{first['tf']:.10f} s",
        "iter": f"{first['iterations']} ({first['trajectory_passes']})",
        "err": e2(first["terminal_error"]),
        "pmp": pmp,
        "time": seconds([x["solve_time_s"] for x in r]),
    })
    if len(first["intervals"]) == len(PAPER_OPTIMUM):
        deviation.append(max(abs(a - b) for a, b in zip(first["intervals"], PAPER_OPTIMUM)))
    else:
        deviation.append(None)

def row(label, key):
    print(f"| {label} | {cols[0][key]} | {cols[1][key]} |")

print()
print("| | default (Newton) | `--gains paper` |")
print("| --- | --- | --- |")
row("status, intervals", "status")
row("tf", "tf")
row("iterations (trajectory passes)", "iter")
row("terminal error (self)", "err")
row("Pontryagin", "pmp")
row(f"solve time (`solve_time_s`), median [min–max] of {runs} `mintime solve` runs", "time")
print()
if all(d is not None for d in deviation):
    print(wrap(f"The intervals of both agree with the paper's true optimum (to its "
               f"4 decimals) within {up2(max(deviation))}."))
else:
    print("The interval counts differ from the paper's true optimum (8).")
EOF
}

# The peer benchmark (bench/compare.sh --json): every row, the goal ratio,
# mintime's scaling figures. Minutes: CasADi builds and JIT compiles.
block_bench() {
    local date load0
    date=$(now)
    load0=$(load1)
    bash bench/compare.sh --repeats "$BENCH_REPEATS" --json >"$tmp/compare.json"
    stamp bench "\`bench/compare.sh --repeats $BENCH_REPEATS --json\`" "$date" "$load0"
    python3 - "$tmp/compare.json" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1], encoding="utf-8"))

def e1(x):
    if x is None:
        return "–"
    m, e = f"{x:.1e}".split("e")
    return f"{m}e{int(e)}"

def ms(x):
    return "–" if x is None else f"{1e3 * x:.1f}"

print()
print(f"tf* = {d['tf_star']:.10f} s ({d['tf_star_source']}).")
print()
print("| method | tf − tf* (s) | re-simulated \\|e\\|∞ | solve (ms), median [min–max] | set-up (s) | ÷ fastest mintime |")
print("| --- | --- | --- | --- | --- | --- |")
for r in d["rows"]:
    st = r.get("solve_s_stats") or {}
    span = (f" [{ms(st.get('min'))}–{ms(st.get('max'))}]" if st.get("min") is not None else "")
    if r.get("error"):
        print(f"| {r['method']} | failed: {r['error'][:60]} | | | | |")
        continue
    ratio = r.get("ratio_to_mintime")
    setup = r.get("setup_s")
    print(f"| {r['method']} | {e1(r.get('tf_error'))} | {e1(r.get('terminal_error'))} | "
          f"{ms(r.get('solve_s'))}{span} | {'–' if setup is None else f'{setup:.2f}'} | "
          f"{'–' if ratio is None else f'{ratio:.1f}'} |")
g = d["goal"]
print()
if d["goal_ratio"] is None:
    print(f"goal_ratio: none ({d['goal_ratio_note']}).")
else:
    print(f"**goal_ratio = {d['goal_ratio']:.1f}**: the fastest CasADi pipeline reaching tf* within "
          f"1e-6 s with re-simulated \\|e\\|∞ ≤ 1e-9 ({g.get('casadi_fastest')}, "
          f"{ms(g.get('casadi_solve_s'))} ms) over the fastest such mintime row "
          f"({g.get('mintime_fastest')}, {ms(g.get('mintime_solve_s'))} ms).")
sc = d.get("mintime_scaling") or {}
tol = sc.get("tolerance") or []
if tol:
    print()
    print("mintime, the same run: tolerance " + ", ".join(
        f"{t['tol']:.0e}: {ms(t['solve_s']['median'])} ms ({t['passes']} passes)" for t in tol) + ";")
    print("weaker motors (the paper's guess formula): " + ", ".join(
        f"u_max {r['u_max']}: {r.get('intervals')} intervals, tf {r.get('tf', float('nan')):.4f} s, "
        f"{r.get('status')}, {r.get('passes')} passes, {ms((r.get('solve_s') or {}).get('median'))} ms"
        for r in sc.get("intervals") or []) + ";")
    print("one learning trial: " + ", ".join(
        f"{t['learner']} learner's update {ms(t['update_s']['median'])} ms" for t in sc.get("learning_trial") or []) + ".")
EOF
}

# The cold-start suite (bench/suite.sh --json): the share verified per
# family and the cases that were not.
block_suite() {
    local date load0
    date=$(now)
    load0=$(load1)
    bash bench/suite.sh --repeats 3 --json >"$tmp/suite.json"
    stamp suite "\`bench/suite.sh --repeats 3 --json\`" "$date" "$load0"
    python3 - "$tmp/suite.json" <<'EOF'
import json, sys
d = json.load(open(sys.argv[1], encoding="utf-8"))
print()
print("| family | cases | converged | verified | median solve (ms) | max (ms) | median passes | max passes |")
print("| --- | --- | --- | --- | --- | --- | --- | --- |")
rows = list(d["families"].items()) + [("overall", d["overall"])]
for name, s in rows:
    print(f"| {name} | {s['cases']} | {100 * s['share_converged']:.1f} % | {100 * s['share_verified']:.1f} % | "
          f"{1e3 * s['median_solve_s']:.1f} | {1e3 * s['max_solve_s']:.1f} | {s['median_passes']:g} | {s['max_passes']:g} |")
bad = [c for c in d["cases"] if c.get("verified") is not True]
if bad:
    print()
    print(f"Not verified ({len(bad)}): " + "; ".join(
        f"{c['family']} {c['case']} ({c.get('status')}" + (f": {c['error']}" if c.get("error") else "") + ")"
        for c in bad) + ".")
print()
print(f"Wall time {d['wall_s']:.1f} s.")
EOF
}

# --- main ------------------------------------------------------------------------

start=$SECONDS
if [ -n "$write" ]; then
    present=$(marked_blocks "$write")
    todo=()
    for name in "${chosen[@]}"; do
        if grep -qx "$name" <<<"$present"; then
            todo+=("$name")
        else
            echo "figures.sh: no figures:$name block in $write; skipped" >&2
        fi
    done
    if [ ${#todo[@]} -eq 0 ]; then
        echo "figures.sh: none of the blocks (${chosen[*]}) is marked in $write" >&2
        exit 1
    fi
    chosen=("${todo[@]}")
fi

# shellcheck source=scripts/lib.sh
. scripts/lib.sh
# Building and running the host binary needs the toolchain and a linker only.
setup_rust minimal >&2
header "build: cargo build --release -p mintime-host" >&2
cargo build --release -p mintime-host >&2
BIN=${CARGO_TARGET_DIR:-target}/release/mintime
MACHINE=$(machine)

for name in "${chosen[@]}"; do
    t0=$SECONDS
    header "measuring: $name" >&2
    {
        echo "<!-- BEGIN figures:$name -->"
        "block_$name"
        echo "<!-- END figures:$name -->"
    } >"$tmp/$name.md"
    echo "---- $name: $((SECONDS - t0)) s" >&2
done

if [ -n "$write" ]; then
    splice "$write" "$tmp" "${chosen[@]}"
    echo "figures.sh: replaced ${chosen[*]} in $write" >&2
else
    first=1
    for name in "${chosen[@]}"; do
        [ $first -eq 1 ] || echo
        first=0
        cat "$tmp/$name.md"
    done
fi
echo "figures.sh: ${chosen[*]} in $((SECONDS - start)) s (build included)" >&2
