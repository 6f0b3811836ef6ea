"""Mesh scaling figures in one run: the reference, Mitsuba and embreex on the same rays, interleaved.

``python -m harness.bench.mesh_scaling [--config full] [--rounds 3] [--threads 1,all]`` prints one JSON line per
(benchmark, thread configuration): Mrays/s of each engine (best of ``--rounds`` interleaved rounds: reference,
Mitsuba, embreex in turn, each a timed call of all the rays) and the ratios × Mitsuba and × embreex (the others'
time / the reference's). A lighter cousin of ``rtbench bench --peers -k mesh`` for the big meshes of the full
configuration, whose 15 gated-style rounds take too long on a 2-core machine; same workers, same inputs, no
output check (the throughput gate's rows do that).
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from harness.bench import catalogue, driver


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="full", choices=("quick", "full"))
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--threads", default="1,all")
    parser.add_argument("-k", dest="select", default="mesh[", help="substring of the benchmark names")
    args = parser.parse_args()
    cores = os.cpu_count() or 1
    for cfg in args.threads.split(","):
        threads = 1 if cfg == "1" else cores
        clock = "cpu" if cfg == "1" else "wall"
        env = {"NUMBA_NUM_THREADS": str(threads), "OMP_WAIT_POLICY": "passive"}
        workers = {"reference": driver.Worker("head", driver.ROOT, {**env, **driver.tree_env(driver.ROOT)})}
        from harness import engines

        peer = engines.bench_kernel_peer()
        for role in (peer, "embreex"):
            if role is None:
                continue
            try:
                workers[role] = (driver.Worker("embreex", None, env) if role == "embreex"
                                 else driver.Worker("peer", None, env, engine=role))
            except driver.WorkerError as exc:
                print(json.dumps({"peer": role, "skipped": str(exc)}), flush=True)
        for b in catalogue.benchmarks(args.config):
            if args.select not in b.name:
                continue
            ok = {}
            for role, w in workers.items():
                r = w.call("setup", name=b.name, config=args.config, threads=threads, clock=clock, frame_scene=None)
                ok[role] = bool(r["supported"])
            best = {role: float("inf") for role in workers if ok[role]}
            for _ in range(args.rounds):
                for role in best:
                    best[role] = min(best[role], workers[role].call("time", reps=1)["s"])
            rays = catalogue.RAYS[args.config]["mesh"]
            row = {"benchmark": b.name, "threads": cfg, "triangles": b.objects, "rays": rays,
                   "mrays": {role: rays / s / 1e6 for role, s in best.items()},
                   "load_average": list(os.getloadavg())}
            for role in (peer, "embreex"):
                if role in best:
                    row[f"x_{role}"] = best[role] / best["reference"]
            print(json.dumps(row), flush=True)
        for w in workers.values():
            w.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
