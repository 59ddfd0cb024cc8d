#!/usr/bin/python3
"""Independent reference for `suremap eval recon` (numpy only, brute-force nearest neighbours).

Definitions as Robbyant/lingbot-map benchmark/ (7-Scenes): optional Sim(3) Umeyama on per-pixel
correspondences, voxel down-sampling (Open3D semantics: cells from min - voxel/2, points averaged),
point-to-point ICP (identity start, max correspondence distance, <= 20 iterations, stop when fitness and
inlier RMSE change by less than 1e-6), then Acc / Comp / Chamfer and precision / recall / F1 (%) at tau.

usage: recon_reference.py PRED.ply GT.ply [--umeyama] [--threshold 0.05] [--voxel 0.0078125]
prints one JSON object (acc, comp, chamfer, precision, recall, f1, pred_points, gt_points).
"""
import json
import sys

import numpy as np


def read_ply(path):
    with open(path, "rb") as f:
        data = f.read()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    header = data[:end].decode("ascii").splitlines()
    count, fields = 0, []
    types = {"float": "<f4", "double": "<f8", "uchar": "u1", "uint8": "u1", "int": "<i4"}
    for line in header:
        t = line.split()
        if t[:2] == ["element", "vertex"]:
            count = int(t[2])
        elif t and t[0] == "property":
            fields.append((t[2], types[t[1]]))
    v = np.frombuffer(data, dtype=np.dtype(fields), count=count, offset=end)
    return np.stack([v["x"], v["y"], v["z"]], axis=1).astype(np.float64)


def similarity(src, dst, with_scale):
    """dst ~ c R src + t (least squares), from the SVD of the cross-covariance."""
    ms, md = src.mean(0), dst.mean(0)
    a, b = src - ms, dst - md
    cov = b.T @ a / len(src)
    u, d, vt = np.linalg.svd(cov)
    s = np.ones(3)
    if np.linalg.det(u) * np.linalg.det(vt) < 0:
        s[2] = -1
    r = u @ np.diag(s) @ vt
    c = (d * s).sum() / (a * a).sum() * len(src) if with_scale else 1.0
    return c, r, md - c * r @ ms


def voxel_down(p, v):
    if v <= 0:
        return p
    lo = p.min(0) - 0.5 * v
    idx = np.floor((p - lo) / v).astype(np.int64)
    _, inv = np.unique(idx, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    sums = np.zeros((inv.max() + 1, 3))
    np.add.at(sums, inv, p)
    return sums / np.bincount(inv)[:, None]


def nearest(src, dst):
    """Distance and index of the nearest dst point of every src point (brute force, in chunks)."""
    dd = (dst * dst).sum(1)
    dist, idx = np.empty(len(src)), np.empty(len(src), dtype=np.int64)
    for k in range(0, len(src), 1024):
        s = src[k:k + 1024]
        d2 = (s * s).sum(1)[:, None] + dd[None, :] - 2.0 * s @ dst.T
        j = d2.argmin(1)
        idx[k:k + 1024] = j
        dist[k:k + 1024] = np.linalg.norm(s - dst[j], axis=1)  # exact distance of the chosen point
    return dist, idx


def icp(src, dst, max_d, iters=20, tol=1e-6):
    r, t = np.eye(3), np.zeros(3)

    def evaluate():
        q = src @ r.T + t
        d, j = nearest(q, dst)
        m = d < max_d
        fit = m.mean()
        rmse = np.sqrt((d[m] ** 2).mean()) if m.any() else 0.0
        return q, j, m, fit, rmse

    q, j, m, fit, rmse = evaluate()
    for _ in range(iters):
        if m.sum() < 3:
            break
        _, dr, dt = similarity(q[m], dst[j[m]], False)
        r, t = dr @ r, dr @ t + dt
        q, j, m, nfit, nrmse = evaluate()
        done = abs(nfit - fit) < tol and abs(nrmse - rmse) < tol
        fit, rmse = nfit, nrmse
        if done:
            break
    return src @ r.T + t


def main(argv):
    pred, gt = read_ply(argv[1]), read_ply(argv[2])
    tau, voxel = 0.05, 4.0 / 512.0
    if "--threshold" in argv:
        tau = float(argv[argv.index("--threshold") + 1])
    if "--voxel" in argv:
        voxel = float(argv[argv.index("--voxel") + 1])
    if "--umeyama" in argv:
        c, r, t = similarity(pred, gt, True)
        pred = c * pred @ r.T + t
    pred, gt = voxel_down(pred, voxel), voxel_down(gt, voxel)
    pred = icp(pred, gt, 0.1)
    d_pg, _ = nearest(pred, gt)
    d_gp, _ = nearest(gt, pred)
    acc, comp = d_pg.mean(), d_gp.mean()
    prec, rec = 100.0 * (d_pg < tau).mean(), 100.0 * (d_gp < tau).mean()
    f1 = 2 * prec * rec / (prec + rec) if prec + rec > 0 else 0.0
    print(json.dumps({"acc": acc, "comp": comp, "chamfer": 0.5 * (acc + comp), "precision": prec,
                      "recall": rec, "f1": f1, "pred_points": len(pred), "gt_points": len(gt)}))


if __name__ == "__main__":
    main(sys.argv)
