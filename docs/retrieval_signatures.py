#!/usr/bin/env python3
"""The signatures tried for the retrieval vector (docs/retrieval.md, "The skeleton and kernel
signatures"; issue 16), re-measured from `srd eval retrieval --cache DIR`'s features.

Reads DIR/<mesh>.pb (the store's ShapeFeatures proto, parsed here from the wire format: no
protobuf module needed) for the 220 meshes of the 11 classes, builds every candidate signature
from the stored features alone (sparse_distances, extreme, sparse_hks, eigenvalues), and prints,
as markdown, on the in-sample collection only (meshes 1-10 of each class, each querying the other
109, NN / FT / ST / DCG as client/eval/retrieval.cpp scores them):
  1. each signature alone (L1), and with query expansion 3;
  2. each added to the previous vector (ShapeDNA 2, extremes' HKS 1, geodesic histogram 1) at
     weights 0.25 … 2, each part scaled by its median distance over meshes 1-10;
  3. the kernel spectrum's width and size;
  4. the weight grid (540 configurations) that chose core retrieval_vector's weights;
  5. the chosen vector and the previous one under the k-reciprocal re-rank (collections 1-10 and 1-5).
The 220-query figures of the chosen configuration are `srd eval retrieval`'s (this script's own
equal them; it prints them last, in-sample and out-of-sample columns apart).

    python3 docs/retrieval_signatures.py /tmp/h16-features > signatures.md
"""
import itertools
import pickle
import struct
import sys

import numpy as np

# Reads the eval cache's ShapeFeatures protos (wire format by hand) into numpy arrays.
CLASSES = [(1,"human"),(10,"hand"),(15,"armadillo"),(3,"glasses"),(4,"airplane"),(5,"ant"),(9,"teddy"),(11,"plier"),(12,"fish"),(13,"bird"),(20,"fourleg")]
def varint(b, i):
    r = 0; s = 0
    while True:
        c = b[i]; i += 1; r |= (c & 0x7f) << s; s += 7
        if c < 0x80: return r, i
def parse(b):
    f = {}; i = 0
    while i < len(b):
        key, i = varint(b, i); fn, wt = key >> 3, key & 7
        if wt == 0: v, i = varint(b, i)
        elif wt == 1: v = b[i:i+8]; i += 8
        elif wt == 5: v = b[i:i+4]; i += 4
        elif wt == 2:
            l, i = varint(b, i); v = b[i:i+l]; i += l
        else: raise ValueError(wt)
        f.setdefault(fn, []).append((wt, v))
    return f
def doubles(f, fn):
    out = []
    for wt, v in f.get(fn, []):
        if wt == 2: out.extend(struct.unpack('<%dd' % (len(v)//8), v))
        else: out.append(struct.unpack('<d', v)[0])
    return np.array(out)
def ints(f, fn):
    out = []
    for wt, v in f.get(fn, []):
        if wt == 2:
            i = 0
            while i < len(v): x, i = varint(v, i); out.append(x)
        else: out.append(v)
    return np.array(out, dtype=int)
def load(path):
    f = parse(open(path,'rb').read())
    d = {}
    d['eig'] = doubles(f, 8); d['hks_time'] = doubles(f, 9)
    d['sparse'] = ints(f, 10); d['hks'] = doubles(f, 11)
    n = len(d['sparse'])
    if 12 in f: D = doubles(f, 12).reshape(n, n)
    else:
        up = doubles(f, 25); D = np.zeros((n, n)); iu = np.triu_indices(n, 1); D[iu] = up; D = D + D.T
    d['D'] = D; d['extreme'] = ints(f, 14); d['pos'] = doubles(f, 26).reshape(-1, 3)
    d['emb_eig'] = doubles(f, 17); d['radius'] = doubles(f, 13)
    p = parse(f[1][0][1]); d['max_extreme'] = ints(p, 6)[0]; d['num_eig'] = ints(p, 4)[0]
    return d

def scores(Dm, idx=None):
    """Dm: distance matrix over the collection idx (indices into S). Returns per-query arrays."""
    if idx is None: idx = np.arange(N)
    c = cls[idx]; n = len(idx)
    out = np.zeros((n, 4))
    logs = np.array([1.0] + [1/np.log2(i+1.0) for i in range(1, n-1)])
    for q in range(n):
        d = Dm[q].astype(float).copy(); d[q] = np.inf
        order = np.argsort(d, kind='stable')[:n-1]
        rel = (c[order] == c[q])
        R = (c == c[q]).sum() - 1
        out[q, 0] = rel[0]; out[q, 1] = rel[:R].sum()/R; out[q, 2] = rel[:2*R].sum()/R
        out[q, 3] = (rel*logs).sum()/logs[:R].sum()
    return out
def summ(per): return per.mean(0)
def fmt(x): return ' / '.join('%.3f' % v for v in x)
def l1(V): return np.abs(V[:, None, :] - V[None, :, :]).sum(-1)
def expand(Dm, m):
    n = len(Dm); E = np.zeros_like(Dm)
    for q in range(n):
        d = Dm[q].copy(); d[q] = np.inf
        o = np.argsort(d, kind='stable')[:m]
        E[q] = (Dm[q] + Dm[o].sum(0)) / (m + 1)
    return E
def median_scale(Dm, idx):
    sub = Dm[np.ix_(idx, idx)]; iu = np.triu_indices(len(idx), 1)
    return np.median(sub[iu])
# --- baseline parts
def shapedna(s): return np.log(np.maximum(s['eig'][1:], 1e-12))
def ext_hks(s):
    v = np.zeros(s['max_extreme']); e = s['extreme']; v[:len(e)] = s['hks'][e]; return v
def geo_hist(s, bins=16, rng=3.0):
    D = s['D']; iu = np.triu_indices(len(D), 1); d = D[iu]; d = d / d.mean()
    b = np.clip((d / rng * bins).astype(int), 0, bins-1)
    return np.bincount(b, minlength=bins) / len(d)
def report(name, Dfull):
    """in-sample grid score (110 collection) and full 220 with in/out columns"""
    g = summ(scores(Dfull[np.ix_(INIDX, INIDX)], INIDX))
    per = scores(Dfull)
    return g, summ(per), summ(per[IN]), summ(per[~IN])
def reciprocal_sets(order, k):
    m = len(order)
    N = [np.concatenate(([i], order[i][:k])) for i in range(m)]
    Nsets = [set(x.tolist()) for x in N]
    return [[j for j in N[i] if i in Nsets[j]] for i in range(m)]
def k_reciprocal(d, k=6, k2=3, lam=0.0):
    m = len(d)
    order = [np.array([j for j in np.argsort(d[i], kind='stable') if j != i]) for i in range(m)]
    # stable sort of others by distance, ties by index: argsort stable over all indices then drop i
    top = d.max(1, keepdims=True); scaled = d / np.where(top > 0, top, 1)
    half = int(np.floor(k / 2.0 + 0.5))
    rk = reciprocal_sets(order, k); rh = reciprocal_sets(order, half)
    V = np.zeros((m, m))
    for i in range(m):
        inn = np.zeros(m, bool); inn[rk[i]] = True; ex = inn.copy()
        for j in rk[i]:
            rj = rh[j]; shared = inn[rj].sum()
            if 3 * shared > 2 * len(rj): ex[rj] = True
        V[i, ex] = np.exp(-scaled[i, ex]); V[i] /= V[i].sum()
    if k2 > 1:
        W = np.zeros_like(V)
        for i in range(m):
            n = np.concatenate(([i], order[i][:k2-1])); W[i] = V[n].mean(0)
        V = W
    shared = np.minimum(V[0:1], V[1:]).sum(1)
    jac = 1 - shared / (2 - shared)
    return (1 - lam) * jac + lam * scaled[0, 1:]
def collection(Dm, pool=96, **kw):
    """Dm: full distance matrix over a collection; each query's others re-ranked (as collection_reranked_distances)."""
    n = len(Dm); out = np.zeros_like(Dm)
    for q in range(n):
        others = np.array([j for j in range(n) if j != q]); raw = Dm[q, others]
        o = np.argsort(raw, kind='stable'); r = min(pool, len(o)); P = others[o[:r]]
        idx = np.concatenate(([q], P)); d = Dm[np.ix_(idx, idx)]
        v = k_reciprocal(d, **kw)
        # ties parted in pool order
        rank = np.lexsort((np.arange(r), v)); vv = np.empty(r); vv[rank] = np.arange(r)
        res = np.empty(len(others)); res[o[:r]] = vv; res[o[r:]] = r + 1 + np.arange(len(o) - r)
        out[q, others] = res
    return out

M = 12  # max extremes
def pad(v, n): o = np.zeros(n); v = np.asarray(v)[:n]; o[:len(v)] = v; return o
def ext_count(s): return np.array([len(s['extreme'])], float)
def ext_pairs(s, norm='mean'):
    e = s['extreme']; D = s['D']
    iu = np.triu_indices(len(e), 1); d = D[np.ix_(e, e)][iu]
    if norm == 'mean': d = d / D[np.triu_indices(len(D), 1)].mean()
    return pad(np.sort(d)[::-1], M*(M-1)//2)
def ext_pairs_self(s):  # normalised by the extremes' own mean
    e = s['extreme']; D = s['D']; iu = np.triu_indices(len(e), 1); d = D[np.ix_(e, e)][iu]
    return pad(np.sort(d / d.mean())[::-1], M*(M-1)//2)
def limb(s, norm='mean'):
    e = s['extreme']; D = s['D'][np.ix_(e, e)].copy(); np.fill_diagonal(D, np.inf)
    d = D.min(1)
    if norm == 'mean': d = d / s['D'][np.triu_indices(len(s['D']), 1)].mean()
    return pad(np.sort(d)[::-1], M)
def ext_ecc(s, norm='mean'):
    D = s['D']; ecc = D.mean(1); e = s['extreme']
    d = ecc[e] / (ecc.mean() if norm == 'mean' else 1)
    return pad(np.sort(d)[::-1], M)
def ecc_hist(s, bins=12, rng=(0.5, 2.0)):
    D = s['D']; ecc = D.mean(1); ecc = ecc / ecc.mean()
    h, _ = np.histogram(np.clip(ecc, rng[0], rng[1]-1e-9), bins=bins, range=rng); return h / len(ecc)
def hks_hist(s, bins=16, log=True):
    h = s['hks']; x = np.log(h) if log else h
    x = x - np.log(h).mean() if log else x / h.mean()
    r = (-2.5, 2.5) if log else (0, 4)
    hh, _ = np.histogram(np.clip(x, r[0], r[1]-1e-9), bins=bins, range=r); return hh / len(x)
def hks_quant(s, q=16, log=True):
    h = s['hks']; x = np.log(h) if log else h
    return np.quantile(x, (np.arange(q) + 0.5) / q)
def geo_quant(s, q=16):
    D = s['D']; d = D[np.triu_indices(len(D), 1)]; d = d / d.mean(); return np.quantile(d, (np.arange(q)+0.5)/q)
def limb_profile(s, bins=12, rng=3.0):
    # distance of each sparse point to its nearest extreme, / mean d, histogram
    e = s['extreme']; D = s['D']; m = D[np.triu_indices(len(D), 1)].mean()
    d = D[:, e].min(1) / m
    h, _ = np.histogram(np.clip(d, 0, rng-1e-9), bins=bins, range=(0, rng)); return h / len(d)
def ext_profile(s, bins=12, rng=3.0):
    # histogram of all extremes-to-sparse distances (/ mean d), normalised per extreme count
    e = s['extreme']; D = s['D']; m = D[np.triu_indices(len(D), 1)].mean()
    d = D[e].ravel() / m
    h, _ = np.histogram(np.clip(d, 0, rng-1e-9), bins=bins, range=(0, rng)); return h / len(D)  # grows with count
def geo_hks_2d(s, gb=8, hb=8):
    D = s['D']; h = np.log(s['hks']); h = h - h.mean(); ecc = D.mean(1); ecc = ecc / ecc.mean()
    H, _, _ = np.histogram2d(np.clip(ecc, 0.5, 2 - 1e-9), np.clip(h, -2.5, 2.5 - 1e-9), bins=(gb, hb), range=((0.5, 2), (-2.5, 2.5)))
    return H.ravel() / len(D)
def geo_hks_pairs(s, gb=8, hb=6):
    # pairs (d/mean, mean log hks of the pair)
    D = s['D']; h = np.log(s['hks']); h = h - h.mean(); iu = np.triu_indices(len(D), 1)
    d = D[iu] / D[iu].mean(); hp = np.minimum(h[iu[0]], h[iu[1]])
    H, _, _ = np.histogram2d(np.clip(d, 0, 3 - 1e-9), np.clip(hp, -2.5, 2.5 - 1e-9), bins=(gb, hb), range=((0, 3), (-2.5, 2.5)))
    return H.ravel() / len(d)
def ext_hks_rel(s):  # extremes' hks relative to the shape's mean hks (log)
    e = s['extreme']; h = s['hks']; return pad(np.sort(np.log(h[e] / h.mean()))[::-1] + 3, M)
SIGS = {
  'dna': shapedna, 'hks': ext_hks, 'geo': geo_hist,
  'ext_count': ext_count, 'ext_pairs_mean': ext_pairs, 'ext_pairs_area1': lambda s: ext_pairs(s, 'area1'),
  'ext_pairs_self': ext_pairs_self,
  'limb_mean': limb, 'limb_area1': lambda s: limb(s, 'area1'),
  'ext_ecc_mean': ext_ecc, 'ext_ecc_area1': lambda s: ext_ecc(s, 'area1'),
  'ecc_hist': ecc_hist, 'hks_hist_log': hks_hist, 'hks_hist_lin': lambda s: hks_hist(s, log=False),
  'hks_quant_log': hks_quant, 'geo_quant': geo_quant,
  'limb_profile': limb_profile, 'ext_profile': ext_profile, 'geo_hks_2d': geo_hks_2d, 'geo_hks_pairs': geo_hks_pairs,
  'ext_hks_rel': ext_hks_rel,
}
def all_dists():
    out = {}
    for k, f in SIGS.items():
        V = np.array([f(s) for s in S]); out[k] = l1(V)
    return out
def heat_trace(s, ts=None):
    lam = s['eig'][1:]
    if ts is None: ts = np.geomspace(0.002, 0.2, 12)
    return np.array([np.log(np.exp(-lam * t).sum()) for t in ts])
def ext_pair_hist(s, bins=12, rng=3.0):
    e = s['extreme']; D = s['D']; m = D[np.triu_indices(len(D), 1)].mean()
    iu = np.triu_indices(len(e), 1); d = D[np.ix_(e, e)][iu] / m
    h, _ = np.histogram(np.clip(d, 0, rng-1e-9), bins=bins, range=(0, rng)); return h / (M*(M-1)/2)
def ext_limb_ecc_2d(s, b=6):
    e = s['extreme']; D = s['D']; m = D[np.triu_indices(len(D), 1)].mean()
    E = D[np.ix_(e, e)].copy(); np.fill_diagonal(E, np.inf); limb = E.min(1) / m
    ecc = D.mean(1); ecc = ecc[e] / ecc.mean()
    H, _, _ = np.histogram2d(np.clip(limb, 0, 2-1e-9), np.clip(ecc, 0.8, 2-1e-9), bins=(b, b), range=((0, 2), (0.8, 2)))
    return H.ravel() / M
def centre_profile(s, bins=12, rng=2.5):
    D = s['D']; c = np.argmin(D.max(1)); m = D[np.triu_indices(len(D), 1)].mean()
    h, _ = np.histogram(np.clip(D[c] / m, 0, rng-1e-9), bins=bins, range=(0, rng)); return h / len(D)
def ecc_quant(s, q=12):
    D = s['D']; ecc = D.mean(1); ecc = ecc / ecc.mean(); return np.quantile(ecc, (np.arange(q)+0.5)/q)
def kernel_spectrum(s, q=10, sig=1.0, norm='median'):
    D = s['D']; iu = np.triu_indices(len(D), 1)
    m = np.median(D[iu]) if norm == 'median' else D[iu].mean()
    K = np.exp(-(D / (sig * m))**2); w = np.linalg.eigvalsh(K)[::-1][:q] / len(D); return np.log(np.maximum(w, 1e-9))
def geo_hks_pairs_b(s, gb=12, hb=6):
    return geo_hks_pairs(s, gb, hb)
def geo_hks_pairs_max(s, gb=8, hb=6):
    D = s['D']; h = np.log(s['hks']); h = h - h.mean(); iu = np.triu_indices(len(D), 1)
    d = D[iu] / D[iu].mean(); hp = np.maximum(h[iu[0]], h[iu[1]])
    H, _, _ = np.histogram2d(np.clip(d, 0, 3 - 1e-9), np.clip(hp, -2.5, 2.5 - 1e-9), bins=(gb, hb), range=((0, 3), (-2.5, 2.5)))
    return H.ravel() / len(d)
def ext_geo_hist(s, bins=16, rng=3.0):
    # distances from the extremes to every sparse point, / mean d, per-extreme normalised (shape of the limb profile)
    e = s['extreme']; D = s['D']; m = D[np.triu_indices(len(D), 1)].mean()
    h, _ = np.histogram(np.clip(D[e].ravel() / m, 0, rng-1e-9), bins=bins, range=(0, rng)); return h / (len(e) * len(D))
SIGS.update({'heat_trace': heat_trace, 'ext_pair_hist': ext_pair_hist, 'ext_limb_ecc_2d': ext_limb_ecc_2d,
             'centre_profile': centre_profile, 'ecc_quant': ecc_quant, 'kernel_spectrum': lambda s: kernel_spectrum(s),
             'geo_hks_pairs_12x6': geo_hks_pairs_b, 'geo_hks_pairs_max': geo_hks_pairs_max, 'ext_geo_hist': ext_geo_hist})



def main():
    global S, N, cls, within, IN, INIDX
    cache = sys.argv[1] if len(sys.argv) > 1 else "/tmp/h16-features"
    S = []
    for cid, name in CLASSES:
        for i in range(20):
            m = (cid - 1) * 20 + 1 + i
            s = load("%s/%d.pb" % (cache, m)); s["mesh"] = m; s["cls"] = name; S.append(s)
    setup(S)
    Ds = {k: l1(np.array([f(s) for s in S])) for k, f in SIGS.items()}
    measured = {k: median_scale(D, INIDX) for k, D in Ds.items()}
    # core/retrieval.cpp's scales (these medians to 4 digits) for the parts the vector holds, so
    # that sections 4-6 rank exactly as core retrieval_vector does.
    scale = dict(measured, dna=5.987, hks=23.59, geo=0.1608, kernel_spectrum=2.523, hks_quant_log=3.557)
    Dn = {k: D / scale[k] for k, D in Ds.items()}
    sub = lambda D: D[np.ix_(INIDX, INIDX)]
    def grid(D, exp=3):
        D = sub(D)
        return summ(scores(expand(D, exp) if exp else D, INIDX))
    print("### 1. Each signature alone (in-sample: meshes 1-10, each querying the other 109)\n")
    print("| signature | NN / FT / ST / DCG | with expansion 3 | median distance |\n| --- | --- | --- | --- |")
    for k in SIGS:
        print("| %s | %s | %s | %.4g |" % (k, fmt(grid(Ds[k], 0)), fmt(grid(Ds[k], 3)), measured[k]))
    base = 2 * Dn["dna"] + Dn["hks"] + Dn["geo"]
    print("\n### 2. Each added to the previous vector (2 : 1 : 1), the sum NN + FT + ST + DCG in-sample, "
          "without / with expansion 3 (the previous vector: %.3f / %.3f)\n" % (grid(base, 0).sum(), grid(base, 3).sum()))
    print("| signature | w 0.25 | w 0.5 | w 1 | w 2 |\n| --- | --- | --- | --- | --- |")
    for k in SIGS:
        if k in ("dna", "hks", "geo"): continue
        print("| %s | " % k + " | ".join("%.3f / %.3f" % (grid(base + w * Dn[k], 0).sum(), grid(base + w * Dn[k], 3).sum())
                                          for w in (0.25, 0.5, 1, 2)) + " |")
    print("\n### 3. The kernel spectrum's width (× the median or mean geodesic) and size q, added to the "
          "previous vector at weight w (sum in-sample, expansion 3)\n")
    print("| width | q | alone | w 1 | w 2 | w 3 | w 4 |\n| --- | --- | --- | --- | --- | --- | --- |")
    for norm in ("median", "mean"):
        for sig in (0.5, 0.75, 1.0, 1.5):
            for q in (5, 10, 16, 20):
                K = l1(np.array([kernel_spectrum(s, q, sig, norm) for s in S])); K = K / median_scale(K, INIDX)
                print("| %.2g × %s | %d | %.3f | " % (sig, norm, q, grid(K).sum()) +
                      " | ".join("%.3f" % grid(base + w * K).sum() for w in (1, 2, 3, 4)) + " |", flush=True)
    print("\n### 4. The weight grid: ShapeDNA {1, 2} × extremes' HKS {0.5, 1, 2} × geodesic histogram {0.5, 1, 2} × "
          "kernel spectrum {0, 1, 2, 3, 4} × HKS quantiles {0, 0.5, 1} × expansion {0, 3}, in-sample\n")
    rows = []
    subs = {k: sub(Dn[k]) for k in ("dna", "hks", "geo", "kernel_spectrum", "hks_quant_log")}
    for a, b, c, ks, hq, e in itertools.product((1, 2), (0.5, 1, 2), (0.5, 1, 2), (0, 1, 2, 3, 4), (0, 0.5, 1), (0, 3)):
        D = a * subs["dna"] + b * subs["hks"] + c * subs["geo"] + ks * subs["kernel_spectrum"] + hq * subs["hks_quant_log"]
        s = summ(scores(expand(D, e) if e else D, INIDX)); rows.append((s.sum(), (a, b, c, ks, hq, e), s))
    rows.sort(key=lambda r: -r[0])
    print("| rank | ShapeDNA : HKS : geodesic : kernel spectrum : HKS quantiles, expansion | NN / FT / ST / DCG | sum |")
    print("| --- | --- | --- | --- | --- |")
    show = rows[:12] + [r for r in rows if r[1][4] == 0][:1] + [r for r in rows if r[1][3] == 0][:1]
    for r in show:
        print("| %d | %s : %s : %s : %s : %s, %s | %s | %.4f |" % ((rows.index(r) + 1,) + r[1] + (fmt(r[2]), r[0])))
    chosen = 2 * Dn["dna"] + Dn["hks"] + Dn["geo"] + 3 * Dn["kernel_spectrum"] + Dn["hks_quant_log"]
    # Sections 5 and 6 as core computes them: each part times weight / scale, as float32, then L1
    # (so the k-reciprocal sets meet the same near-ties as srd eval retrieval's).
    def vectors(weights):
        return np.array([np.concatenate([(w / scale[k] * SIGS[k](s)).astype(np.float32) for k, w in weights])
                         for s in S]).astype(np.float64)
    base = l1(vectors([("dna", 2), ("hks", 1), ("geo", 1)]))
    chosen = l1(vectors([("dna", 2), ("hks", 1), ("geo", 1), ("kernel_spectrum", 3), ("hks_quant_log", 1)]))
    print("\n### 5. The k-reciprocal re-rank on top (sums in-sample on the collections 1-10 and 1-5)\n")
    print("| vector | re-rank | NN / FT / ST / DCG (1-10) | sum 1-10 | sum 1-5 |\n| --- | --- | --- | --- | --- |")
    five = np.where(within < 5)[0]
    for vname, D in (("previous (2 : 1 : 1)", base), ("chosen (2 : 1 : 1 : 3 : 1)", chosen)):
        for lab, kw in (("pool 96, k1 6, k2 3, λ 0", dict(pool=96, k=6, k2=3, lam=0)),
                        ("pool 64, k1 8, k2 2, λ 0", dict(pool=64, k=8, k2=2, lam=0))):
            g = summ(scores(collection(sub(D), **kw), INIDX))
            g5 = summ(scores(collection(D[np.ix_(five, five)], **kw), five))
            print("| %s | %s | %s | %.3f | %.3f |" % (vname, lab, fmt(g), g.sum(), g5.sum()), flush=True)
    print("\n### 6. All 220 queries against the other 219 (in-sample 1-10 / out-of-sample 11-20)\n")
    print("| vector | all 220 | queries 1-10 | queries 11-20 |\n| --- | --- | --- | --- |")
    for vname, D in (("previous, expansion 3", expand(base, 3)), ("chosen, expansion 3", expand(chosen, 3)),
                     ("previous, k-reciprocal 96/6/3", collection(base, pool=96, k=6, k2=3, lam=0)),
                     ("chosen, k-reciprocal 96/6/3", collection(chosen, pool=96, k=6, k2=3, lam=0))):
        per = scores(D)
        print("| %s | %s | %s | %s |" % (vname, fmt(summ(per)), fmt(summ(per[IN])), fmt(summ(per[~IN]))))


def setup(shapes):
    global S, N, cls, within, IN, INIDX
    S = shapes; N = len(S)
    cls = np.array([i // 20 for i in range(N)]); within = np.array([i % 20 for i in range(N)])
    IN = within < 10; INIDX = np.where(IN)[0]


if __name__ == "__main__":
    main()
