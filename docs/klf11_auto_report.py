#!/usr/bin/env python3
"""KLF11 with label-free consensus (issue 16, deliverable 4): docs/results/klf11_auto.{json,md}.

Reads the JSON of

    srd eval correspondence --classes human,hand,armadillo \
        --methods partial,partial+consensus,partial+auto --cache DIR --validate-exact 0 --out RAW

and BIM's own result files, and writes per class and method the KLF11 figures over all pairs and
over the pairs whose source is mesh 1-10 of its class (in-sample: where the issue chooses
parameters) and 11-20 (out-of-sample), the flipped pairs by name, and for +auto how much of each
collection is the source's own class (a figure the matcher never sees).

    docs/klf11_auto_report.py RAW.json SHREC07_DIR OUT_PREFIX   # e.g. docs/results/klf11_auto
"""
import json
import sys

def bim_pair(root, s, t):
    """BIM's per-label errors (its Stats section) and its StatsWithFlip verdict, as the eval reads them."""
    path = f"{root}/bim/results/BenchResult_BlendedMap_{s}_to_{t}.txt"
    section, errors, flipped = None, None, None
    for line in open(path):
        if line and line[0] not in "\t ":
            section = line.strip()
            continue
        if section == "Stats:" and "PerSampleErrors" in line:
            inner = line[line.index("[") + 1:line.rindex("]")]
            errors = [float(x) for x in inner.replace(",", " ").split()]
        if section == "StatsWithFlip:" and "Flipped" in line and flipped is None:
            flipped = "true" in line
    return errors, flipped


def summary(pairs):
    errors = [e for p in pairs for e in p["errors"]]
    n = len(errors)
    return {"pairs": len(pairs), "points": n,
            "within_0.10": sum(e <= 0.10 for e in errors) / n if n else 0.0,
            "within_0.25": sum(e <= 0.25 for e in errors) / n if n else 0.0,
            "mean_error": sum(errors) / n if n else 0.0,
            "flipped_pairs": sum(bool(p["flipped"]) for p in pairs),
            "flipped": [f"{p['source']}->{p['target']}" for p in pairs if p["flipped"]]}


def halves(pairs):
    """SHREC'07 numbers its meshes 20 a class: mesh m is number (m - 1) % 20 + 1 of its class."""
    return {"all": pairs,
            "sources_1_10": [p for p in pairs if (p["source"] - 1) % 20 < 10],
            "sources_11_20": [p for p in pairs if (p["source"] - 1) % 20 >= 10]}


def main():
    raw_path, root, prefix = sys.argv[1:4]
    raw = json.load(open(raw_path))
    out = {"source": raw_path, "auto_k": raw.get("auto_k"), "seconds": raw.get("seconds"), "classes": {}}
    rows = []
    for cls, methods in raw["classes"].items():
        c = {}
        pairs_of = {}
        for name, m in methods.items():
            if name == "bim":
                continue
            pairs_of[name] = m["pairs_detail"]
        sources = [(p["source"], p["target"]) for p in next(iter(pairs_of.values()))]
        bim = []
        for s, t in sources:
            errors, flipped = bim_pair(root, s, t)
            bim.append({"source": s, "target": t, "errors": errors, "flipped": flipped})
        pairs_of["BIM"] = bim
        for name, pairs in pairs_of.items():
            entry = {half: summary(ps) for half, ps in halves(pairs).items()}
            if name != "BIM":
                entry["median_match_seconds"] = methods[name]["median_match_seconds"]
                through = [p for p in pairs if p.get("consensus_through", -1) >= 0]
                if "consensus_through" in pairs[0]:
                    entry["replaced_pairs"] = [f"{p['source']}->{p['target']} via {p['consensus_through']}" for p in through]
            if pairs and "consensus_collection" in pairs[0]:
                for half, ps in halves(pairs).items():
                    n = sum(len(p["consensus_collection"]) for p in ps)
                    entry[half]["collection_all_same_class_pairs"] = sum(
                        p["collection_same_class"] == len(p["consensus_collection"]) for p in ps)
                    entry[half]["collection_same_class_fraction"] = sum(p["collection_same_class"] for p in ps) / n
                entry["collections"] = {f"{p['source']}->{p['target']}": p["consensus_collection"] for p in pairs}
            c[name] = entry
            for half in ("all", "sources_1_10", "sources_11_20"):
                s = entry[half]
                same = ""
                if "collection_all_same_class_pairs" in s:
                    same = f"{s['collection_all_same_class_pairs']} of {s['pairs']} ({s['collection_same_class_fraction']:.3f})"
                rows.append(f"| {cls} | {name} | {half.replace('sources_', 'sources ').replace('_', '-')} | {s['pairs']} | "
                            f"{s['within_0.10']:.3f} | {s['within_0.25']:.3f} | {s['mean_error']:.3f} | "
                            f"{s['flipped_pairs']} | {', '.join(s['flipped']) or '-'} | {same or '-'} |")
        out["classes"][cls] = c
    json.dump(out, open(prefix + ".json", "w"), indent=1)
    header = ("| class | method | pairs by source | pairs | ≤ 0.10 | ≤ 0.25 | mean error | flipped | flipped pairs | "
              "auto collection all same-class (fraction same-class) |\n"
              "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n")
    open(prefix + "_table.md", "w").write(header + "\n".join(rows) + "\n")
    print(header + "\n".join(rows))


if __name__ == "__main__":
    main()
