#!/usr/bin/env python3
"""Issue 15's "Checked by" through srd-server (docs/chirality.md, "Retrieve decides as the matcher").

Starts srd-server on 127.0.0.1 (a free port) over a temporary store, ingests the 20 SHREC'07 hands
181-200 and their exact mirrors (x -> -x, each face's winding reversed: core mirrored(), as
`srd eval chirality` makes them), then for each of the 40 runs

    srd retrieve ID --chirality any  -k 39 --json
    srd retrieve ID --chirality same -k 39 --json

and scores the hits' `mirrored` against the handedness `srd eval chirality` uses (the junction
frame; read from its JSON, docs/results/chirality.json) and, pair by pair, against the eval's own
kAny match, and the same-AUC of the `same` order: per
query, the share of (same-handed, opposite-handed) target pairs ranked in that order, averaged over
the queries; and the queries whose own exact mirror ranks below every same-handed hand. Columns as the eval's: in-sample (181-190 queries and targets), out-of-sample (191-200
queries, every hand a target), all.

    python3 docs/chirality_retrieve.py build [docs/results/chirality.json] [SHREC07_MESHES]
"""
import json
import os
import re
import socket
import subprocess
import sys
import tempfile
import time


def mirror_off(src, dst):
    """The OFF file's mirror: each vertex's x negated in the text (exact), faces a b c -> a c b."""
    tokens = open(src).read().split()
    assert tokens[0] == "OFF", src
    nv, nf = int(tokens[1]), int(tokens[2])
    out = ["OFF", f"{nv} {nf} {tokens[3]}"]
    i = 4
    for _ in range(nv):
        x, y, z = tokens[i:i + 3]
        x = x[1:] if x.startswith("-") else "-" + x
        out.append(f"{x} {y} {z}")
        i += 3
    for _ in range(nf):
        n = int(tokens[i])
        assert n == 3, f"{src}: a face of {n} vertices"
        a, b, c = tokens[i + 1:i + 4]
        out.append(f"3 {a} {c} {b}")
        i += 4
    open(dst, "w").write("\n".join(out) + "\n")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    truth_json = sys.argv[2] if len(sys.argv) > 2 else "docs/results/chirality.json"
    meshes = sys.argv[3] if len(sys.argv) > 3 else "/work/shared/data/shrec07/meshes"
    srd, server = f"{build}/client/srd", f"{build}/server/srd-server"
    evaluation = json.load(open(truth_json))
    handedness = {s["name"]: s["handedness"] for s in evaluation["shapes"] if s["group"] == "hand"}
    matcher = {(p["a"], p["b"]): p["mirrored"] for p in evaluation["pairs"] if p["a"] in handedness}
    names = [f"{m}{suffix}" for m in range(181, 201) for suffix in ("", "m")]
    with tempfile.TemporaryDirectory(prefix="srd-chirality-") as tmp:
        files = []
        for m in range(181, 201):
            files.append(f"{meshes}/{m}.off")
            mirror_off(f"{meshes}/{m}.off", f"{tmp}/{m}m.off")
            files.append(f"{tmp}/{m}m.off")
        address = f"127.0.0.1:{free_port()}"
        proc = subprocess.Popen([server, "--db", f"{tmp}/db", "--listen", address], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        try:
            for _ in range(100):
                if subprocess.run([srd, "health", "--server", address], capture_output=True).returncode == 0:
                    break
                time.sleep(0.2)
            t0 = time.time()
            subprocess.run([srd, "ingest", *files, "--server", address], check=True, capture_output=True)
            ingest_s = time.time() - t0
            answers = {}
            t0 = time.time()
            for chirality in ("any", "same"):
                for q in names:
                    out = subprocess.run([srd, "retrieve", q, "--chirality", chirality, "-k", "39", "--json",
                                          "--server", address], check=True, capture_output=True, text=True).stdout
                    answers[chirality, q] = json.loads(out)["hits"]
            retrieve_s = time.time() - t0
        finally:
            proc.terminate()
            proc.wait()

    def base(n):
        return int(re.match(r"\d+", n).group())

    in_sample = lambda n: base(n) <= 190
    columns = [("hands in-sample (181-190)", in_sample, in_sample),
               ("hands out-of-sample (191-200 queries)", lambda n: not in_sample(n), lambda n: True),
               ("hands, all", lambda n: True, lambda n: True)]
    result = {"ingest_seconds": ingest_s, "retrieve_seconds": retrieve_s, "columns": {}}
    print("| column | pairs | accuracy of `mirrored` (any) | the same with `same` | AUC same | own mirror below every "
          "same-handed hand (`same`) | frame decided (any) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    for title, query, target in columns:
        pairs = right = right_same = frames = 0
        aucs = []
        own_below = queries = 0
        for q in filter(query, names):
            for chirality in ("any", "same"):
                hits = [h for h in answers[chirality, q] if target(h["id"])]
                for h in hits:
                    truth = handedness[q] != handedness[h["id"]]
                    if chirality == "any":
                        pairs += 1
                        right += h["mirrored"] == truth
                        frames += h.get("chirality_frame") is not None
                    else:
                        right_same += h["mirrored"] == truth
                if chirality == "same":
                    same = [i for i, h in enumerate(hits) if handedness[h["id"]] == handedness[q]]
                    other = [i for i, h in enumerate(hits) if handedness[h["id"]] != handedness[q]]
                    total = len(same) * len(other)
                    aucs.append(sum(i < j for i in same for j in other) / total if total else 1.0)
                    own = [i for i, h in enumerate(hits) if base(h["id"]) == base(q) and h["id"] != q]
                    queries += 1
                    own_below += bool(own) and all(own[0] > i for i in same)
        row = {"pairs": pairs, "accuracy": right / pairs, "accuracy_same": right_same / pairs,
               "auc_same": sum(aucs) / len(aucs), "own_mirror_below": own_below, "queries": queries,
               "frame_decided": frames}
        result["columns"][title] = row
        print(f"| {title} | {pairs} | {row['accuracy']:.3f} | {row['accuracy_same']:.3f} | {row['auc_same']:.3f} | "
              f"{own_below} / {queries} | {frames} / {pairs} |")
    # Pair by pair against the eval's kAny match (`srd match --chirality any`'s decision).
    differ = sum(h["mirrored"] != matcher[q, h["id"]] for (c, q), hits in answers.items() for h in hits)
    result["pairs_differing_from_the_eval"] = differ
    print(f"hits whose mirrored differs from the eval's kAny match: {differ} of {sum(map(len, answers.values()))}")
    print(f"ingest {ingest_s:.1f} s, 80 retrieves {retrieve_s:.1f} s")
    json.dump(result, open(os.environ.get("SRD_CHIRALITY_RETRIEVE_JSON", os.devnull), "w"), indent=1)


if __name__ == "__main__":
    main()
