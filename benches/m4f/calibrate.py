#!/usr/bin/env python3
"""The Cortex-M4F cost model of a control step, from the `model` lines of the
step-cost program's output (benches/m4f, run under QEMU with -icount shift=0):

    instructions per step = c0 + starts * (per_start + iterations * per_iteration[method])

per plant and shape (mixed math; `cartpole-k20` is the cart-pole at horizon 20,
`car-l3-n1-k5` the car with 3 lanes, a planner for 1 other car and horizon 5). `starts`
is the number of initializations (plus the warm start), and an iteration is a forward
and a reverse pass for `gradient` and `projected`, a trial's forward pass with its cost
and (at most) a reverse pass for `armijo` (the worst case of
`mpc_core::Config::worst_case_passes`). Fitted by least squares of the relative errors
to every `model` line of the plant; each line's count must lie within 5 % of the model.
The car's work depends on the data (its collision bump and road edge call `exp` only
where they are non-zero; its straight first initialization stays on the road and costs
less than those that steer off it), so its lines are means over scenario 1's recorded
steps. A method with no line has no price in the model, and the tuner refuses to price
it.

    calibrate.py <log> <cost-model.json>            # fit and write the model
    calibrate.py --check <log> <cost-model.json>    # refit, compare with the file

--check fails when a count is more than 5 % off the committed model (the code's cost
changed: run benches/m4f/run.sh --update and commit the new model)."""
import json
import sys

TOLERANCE = 0.05


def lines(log, kind="model"):
    out = {}
    for line in open(log):
        w = line.split()
        if len(w) == 8 and w[0] == kind:
            plant, method, iters, inits, f, r, n = w[1], w[2], int(w[3]), int(w[4]), int(w[5]), int(w[6]), int(w[7])
            out.setdefault(plant, []).append((method, iters, inits, f, r, n))
    return out


def features(method, iters, inits, methods):
    """The model's terms of one line: 1, starts, then per method of `methods` its
    iterations over all starts."""
    out = [1.0, float(inits)]
    for m in methods:
        mine = (method == "armijo") == (m == "armijo")
        out.append(float(iters * inits) if mine else 0.0)
    return tuple(out)


def solve(a, b):
    """Gaussian elimination with partial pivoting."""
    n = len(b)
    m = [row[:] + [v] for row, v in zip(a, b)]
    for i in range(n):
        p = max(range(i, n), key=lambda k: abs(m[k][i]))
        m[i], m[p] = m[p], m[i]
        for k in range(n):
            if k != i:
                q = m[k][i] / m[i][i]
                m[k] = [x - q * y for x, y in zip(m[k], m[i])]
    return [m[i][n] / m[i][i] for i in range(n)]


def fit(rows):
    """Least squares of the relative errors over `rows`; a method without a line gets
    no per-iteration price (`projected` shares `gradient`'s: the same passes)."""
    methods = []
    if any(method != "armijo" for (method, *_) in rows):
        methods.append("gradient")
    if any(method == "armijo" for (method, *_) in rows):
        methods.append("armijo")
    xs = [features(method, iters, inits, methods) for (method, iters, inits, _, _, _) in rows]
    ys = [float(n) for (*_, n) in rows]
    k = len(xs[0])
    # Relative errors are what the check judges: each line weighs 1 / count².
    ws = [1.0 / (y * y) for y in ys]
    ata = [[sum(w * x[i] * x[j] for x, w in zip(xs, ws)) for j in range(k)] for i in range(k)]
    aty = [sum(w * x[i] * y for x, y, w in zip(xs, ys, ws)) for i in range(k)]
    c = solve(ata, aty)
    per = {m: round(c[2 + k]) for k, m in enumerate(methods)}
    if "gradient" in per:
        per["projected"] = per["gradient"]
    return {"c0": round(c[0]), "per_start": round(c[1]), "per_iteration": per}


def predict(model, method, iters, inits):
    return model["c0"] + inits * (model["per_start"] + iters * model["per_iteration"][method])


def report(plants, models):
    ok = True
    for plant, rows in sorted(plants.items()):
        m = models.get(plant)
        if m is None:
            print(f"{plant}: no model")
            ok = False
            continue
        per = m["per_iteration"]
        prices = ", ".join(f"{per[k]} ({k})" for k in sorted(per))
        print(f"{plant}: {m['c0']} + starts * ({m['per_start']} + iterations * price), price {prices}")
        for method, iters, inits, f, r, n in rows:
            if method not in per:
                print(f"  {method}: not in the model")
                ok = False
                continue
            p = predict(m, method, iters, inits)
            err = (n - p) / p
            flag = "" if abs(err) <= TOLERANCE else "  OUT OF 5 %"
            ok = ok and not flag
            print(f"  {method:9} {iters:3} iterations {inits} inits: measured {n:8}, model {p:8} ({100 * err:+.2f} %){flag}")
    return ok


def main(argv):
    check = argv[:1] == ["--check"]
    if check:
        argv = argv[1:]
    log, path = argv
    plants = lines(log)
    if not plants:
        sys.exit(f"{log}: no `model` lines")
    if check:
        models = json.load(open(path))["plants"]
    else:
        models = {p: fit(rows) for p, rows in plants.items()}
        doc = {
            "about": "Cortex-M4F instructions per control step (mixed math) = c0 + starts * (per_start + "
            "iterations * per_iteration[method]), starts = initializations (+1 with the warm start); "
            "one model per plant and shape (<plant>-k<horizon>; the car: car-l<lanes>-n<agents>-k<horizon>); "
            "fitted to QEMU counts by benches/m4f/calibrate.py",
            "plants": models,
        }
        with open(path, "w") as f:
            json.dump(doc, f, indent=2, sort_keys=True)
            f.write("\n")
    ok = report(plants, models)
    if not ok:
        sys.exit("the cost model is more than 5 % off a measured count")


if __name__ == "__main__":
    main(sys.argv[1:])
