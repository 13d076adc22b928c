#!/usr/bin/env python3
"""The Cortex-M4F cost model of a control step, from the `model` lines of the
step-cost program's output (benches/m4f, run under QEMU with -icount shift=0):

    instructions per step = c0 + per_start * starts
                          + per_iteration[method] * starts * iterations

per plant (mixed math), where `starts` is the number of initializations (plus the warm
start) and `per_iteration` the cost of one gradient iteration of the method: a forward
and a reverse pass for `gradient` and `projected`, a trial's forward pass with its
cost and (at most) a reverse pass for `armijo` (the worst case of
`mpc_core::Config::worst_case_passes`). Fitted by least squares to every `model` line
of the plant; each line's count must lie within 5 % of the model.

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


def features(method, iters, inits):
    grad = inits * iters if method != "armijo" else 0
    arm = inits * iters if method == "armijo" else 0
    return (1.0, float(inits), float(grad), float(arm))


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
    xs = [features(method, iters, inits) for (method, iters, inits, _, _, _) in rows]
    ys = [float(n) for (*_, n) in rows]
    k = len(xs[0])
    ata = [[sum(x[i] * x[j] for x in xs) for j in range(k)] for i in range(k)]
    aty = [sum(x[i] * y for x, y in zip(xs, ys)) for i in range(k)]
    c0, start, grad, arm = solve(ata, aty)
    return {
        "c0": round(c0),
        "per_start": round(start),
        "per_iteration": {"gradient": round(grad), "projected": round(grad), "armijo": round(arm)},
    }


def predict(model, method, iters, inits):
    return model["c0"] + inits * (model["per_start"] + iters * model["per_iteration"][method])


def report(plants, models, gate=True):
    ok = True
    for plant, rows in sorted(plants.items()):
        m = models.get(plant)
        if m is None:
            print(f"{plant}: no model")
            ok = False
            continue
        per = m["per_iteration"]
        print(
            f"{plant}: {m['c0']} + starts * ({m['per_start']} + iterations * "
            f"{per['gradient']} (gradient, projected) or {per['armijo']} (armijo))"
        )
        for method, iters, inits, f, r, n in rows:
            p = predict(m, method, iters, inits)
            err = (n - p) / p
            flag = "" if abs(err) <= TOLERANCE or not gate else "  OUT OF 5 %"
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
            "fitted to QEMU counts by benches/m4f/calibrate.py",
            "plants": models,
        }
        with open(path, "w") as f:
            json.dump(doc, f, indent=2, sort_keys=True)
            f.write("\n")
    ok = report(plants, models)
    # Plants whose work depends on the data (`measure` lines): fitted the same way and
    # reported, for the record, not checked.
    measured = lines(log, "measure")
    if measured:
        print("fitted the same way, not checked (the work depends on the data):")
        report(measured, {p: fit(rows) for p, rows in measured.items()}, gate=False)
    if not ok:
        sys.exit("the cost model is more than 5 % off a measured count")


if __name__ == "__main__":
    main(sys.argv[1:])
