#!/usr/bin/env python3
"""The cost model's price of a trace's planner: the Cortex-M4F instructions per control
step that benches/m4f/cost-model.json gives the planner a firmware trace records (its
plant and shape, method, iterations and starts), what `tuner frontier` and `tuner
search --max-instructions` budget with. Prints the price, or `-` if the model has none
(another shape, method or math). Run by firmware/report.sh, which sets it beside the
firmware's measured count.

    model_price.py <trace> [<cost-model.json>]
"""
import json
import os
import sys

M4F = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "benches", "m4f")
sys.path.insert(0, M4F)
sys.dont_write_bytecode = True
from calibrate import predict  # noqa: E402  (the model's formula, in one place)


def planner_of(path):
    """The shape, method, iterations, starts and math of a trace's planner."""
    fields = {}
    inits = 0
    for line in open(path, encoding="utf-8"):
        w = line.split()
        if not w or w[0].startswith("#"):
            continue
        if w[0] == "init":
            inits += 1
        elif w[0] == "planner":
            fields.update(dict(zip(w[1::2], w[2::2])))
        elif w[0] in ("plant", "math", "horizon", "lanes", "agents"):
            fields[w[0]] = w[1]
        elif w[0] == "step":
            break
    plant = fields.get("plant", "car")
    k = fields["horizon"]
    shape = f"car-l{fields['lanes']}-n{fields['agents']}-k{k}" if plant == "car" else f"{plant}-k{k}"
    starts = inits + (1 if fields.get("warm_start") == "true" else 0)
    return shape, fields.get("method", "gradient"), int(fields["iterations"]), starts, fields["math"]


def main(argv):
    trace = argv[0]
    model_path = argv[1] if len(argv) > 1 else os.path.join(M4F, "cost-model.json")
    models = json.load(open(model_path, encoding="utf-8"))["plants"]
    shape, method, iterations, starts, math = planner_of(trace)
    m = models.get(shape)
    if math != "mixed" or m is None or method not in m["per_iteration"]:
        print("-")
        return
    print(round(predict(m, method, iterations, starts)))


if __name__ == "__main__":
    main(sys.argv[1:])
