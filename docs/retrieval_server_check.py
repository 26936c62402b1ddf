#!/usr/bin/env python3
"""Issue 16's "Checked by" through srd-server (docs/retrieval.md, "Retrieve through srd-server").

Starts srd-server on 127.0.0.1 (a free port, --max-k 219) over a temporary store, ingests the 220
SHREC'07 meshes of the 11 classes `srd eval retrieval` scores, then for each of them

    srd retrieve ID -k 219 --chirality any --json

and scores the hits with the Princeton Shape Benchmark's NN, first tier, second tier and DCG
(client/eval/retrieval.cpp's definitions), overall and for the queries 1-10 / 11-20 of each
class, as `srd eval retrieval` prints them; with the eval's JSON (its `srd_retrieve` row) it
prints the differences too.

    python3 docs/retrieval_server_check.py build [EVAL.json] [SHREC07_MESHES]
"""
import json
import math
import os
import socket
import subprocess
import sys
import tempfile
import time

CLASSES = [1, 10, 15, 3, 4, 5, 9, 11, 12, 13, 20]  # SHREC'07 class ids, docs/retrieval.md's order


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def scores(ranking, cls, query):
    relevant = sum(1 for c in cls.values() if c == cls[query]) - 1
    rel = [cls[r] == cls[query] for r in ranking]
    dcg = sum((1 if i == 0 else 1 / math.log2(i + 1)) for i, r in enumerate(rel) if r)
    ideal = sum((1 if i == 0 else 1 / math.log2(i + 1)) for i in range(relevant))
    return [float(rel[0]), sum(rel[:relevant]) / relevant, sum(rel[:2 * relevant]) / relevant, dcg / ideal]


def main():
    build = sys.argv[1] if len(sys.argv) > 1 else "build"
    evaluation = json.load(open(sys.argv[2])) if len(sys.argv) > 2 else None
    meshes = sys.argv[3] if len(sys.argv) > 3 else "/work/shared/data/shrec07/meshes"
    srd, server = f"{build}/client/srd", f"{build}/server/srd-server"
    ids = [(c - 1) * 20 + 1 + i for c in CLASSES for i in range(20)]
    cls = {str(m): (m - 1) // 20 for m in ids}
    with tempfile.TemporaryDirectory(prefix="srd-retrieval-") as tmp:
        address = f"127.0.0.1:{free_port()}"
        proc = subprocess.Popen([server, "--db", f"{tmp}/db", "--listen", address, "--max-k", "219"],
                                stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        try:
            for _ in range(100):
                if subprocess.run([srd, "health", "--server", address], capture_output=True).returncode == 0:
                    break
                time.sleep(0.2)
            t0 = time.time()
            subprocess.run([srd, "ingest", *[f"{meshes}/{m}.off" for m in ids], "--server", address], check=True,
                           capture_output=True)
            ingest_s = time.time() - t0
            t0 = time.time()
            hits = {}
            for m in ids:
                out = subprocess.run([srd, "retrieve", str(m), "-k", "219", "--chirality", "any", "--json",
                                      "--server", address], check=True, capture_output=True, text=True).stdout
                hits[str(m)] = [h["id"] for h in json.loads(out)["hits"]]
            retrieve_s = time.time() - t0
        finally:
            proc.terminate()
            proc.wait()
    for q, h in hits.items():
        assert len(h) == 219 and q not in h and set(h) == set(cls) - {q}, f"query {q}: not every other shape once"
    per = {q: scores(h, cls, q) for q, h in hits.items()}
    columns = [("all 220", lambda m: True), ("meshes 1-10 of each class", lambda m: (m - 1) % 20 < 10),
               ("meshes 11-20", lambda m: (m - 1) % 20 >= 10)]
    key = {"all 220": "overall", "meshes 1-10 of each class": "meshes_1_10", "meshes 11-20": "meshes_11_20"}
    result = {"ingest_seconds": ingest_s, "retrieve_seconds": retrieve_s, "columns": {}}
    print("| queries | NN | FT | ST | DCG | srd eval retrieval's srd_retrieve |")
    print("| --- | --- | --- | --- | --- | --- |")
    for title, keep in columns:
        rows = [per[str(m)] for m in ids if keep(m)]
        mean = [sum(r[i] for r in rows) / len(rows) for i in range(4)]
        result["columns"][title] = dict(zip(["nn", "first_tier", "second_tier", "dcg"], mean))
        other = ""
        if evaluation:
            e = evaluation["methods"]["srd_retrieve"][key[title]]
            other = " / ".join(f"{e[k]:.3f}" for k in ("nn", "first_tier", "second_tier", "dcg"))
            result["columns"][title]["eval"] = other
        print(f"| {title} ({len(rows)}) | " + " | ".join(f"{x:.3f}" for x in mean) + f" | {other} |")
    print(f"ingest {ingest_s:.1f} s, 220 retrieves {retrieve_s:.1f} s")
    json.dump({"result": result, "hits": hits}, open(os.environ.get("SRD_RETRIEVAL_CHECK_JSON", os.devnull), "w"))


if __name__ == "__main__":
    main()
