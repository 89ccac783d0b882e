"""How many listed ellipse pairs a Perram–Wertheim test of the bodies scaled by 1 + s/(2 b_min)
would drop at a rebuild (those bodies contain the bodies grown by s/2, so apart at that scale
means the grown bodies are apart). Reads a state file (format of src/io/state_file.rs) and
counts, for each skin s given, the pairs whose bounding circles come within s, those touching
(max F < 1), the pairs the centre-line test keeps (the code's pruned list), and how many of
those the scaled Perram–Wertheim test proves apart (docs/BENCHMARKS.md, "fifteenth step").

usage: python3 prune_pw_diag.py STATE_FILE SKIN [SKIN ...]"""
import json, struct, sys
import numpy as np

def read_state(path):
    b = open(path, 'rb').read()
    assert b[:8] == b'ARRESTST'
    ver = struct.unpack('<I', b[8:12])[0]
    hl = struct.unpack('<Q', b[12:20])[0]
    h = json.loads(b[20:20 + hl]); at = 20 + hl
    n, nb, nt = h['counts']; T = n + nb + nt
    def f64(k):
        nonlocal at
        v = np.frombuffer(b, '<f8', k, at); at += 8 * k; return v
    pose = f64(5 * T).reshape(T, 5); a = f64(T); bb = f64(T)
    return h, pose, a, bb, (n, nb, nt)

def main(path, s):
    h, pose, a, b, (n, nb, nt) = read_state(path)
    lx = h['lx']; T = len(a)
    x = np.mod(pose[:, 0], lx); y = pose[:, 1]; th = pose[:, 2]
    group = np.array([0] * n + [1] * nb + [2] * nt)
    ex, ey = np.cos(th), np.sin(th)
    # all pairs with bounding circles within s (brute force, minimum image in x)
    I, J = np.triu_indices(T, 1)
    keep = ~((group[I] == group[J]) & (group[I] > 0))
    I, J = I[keep], J[keep]
    dx = x[J] - x[I]; dx -= lx * np.round(dx / lx); dy = y[J] - y[I]
    d = np.hypot(dx, dy)
    m = d < a[I] + a[J] + s
    I, J, dx, dy, d = I[m], J[m], dx[m], dy[m], d[m]
    ux, uy = dx / d, dy / d
    def support(k):  # h_k(r̂) = sqrt(a²(r̂·e)² + b²(r̂·e⊥)²)
        pe = ux * ex[k] + uy * ey[k]; pp = -ux * ey[k] + uy * ex[k]
        return np.sqrt(a[k] ** 2 * pe ** 2 + b[k] ** 2 * pp ** 2)
    centre = support(I) + support(J) + s > d
    # PW: F(λ) = λ(1−λ) rᵀ C⁻¹ r, C = (1−λ) M_i + λ M_j, M = a² e eᵀ + b² e⊥ e⊥ᵀ
    def M(k):
        c, sn = ex[k], ey[k]
        return (a[k]**2 * c * c + b[k]**2 * sn * sn, (a[k]**2 - b[k]**2) * c * sn, a[k]**2 * sn * sn + b[k]**2 * c * c)
    mi, mj = M(I), M(J)
    lam = np.linspace(1e-3, 1 - 1e-3, 999)[:, None]
    c11 = (1 - lam) * mi[0] + lam * mj[0]; c12 = (1 - lam) * mi[1] + lam * mj[1]; c22 = (1 - lam) * mi[2] + lam * mj[2]
    det = c11 * c22 - c12 ** 2
    q = (c22 * dx ** 2 - 2 * c12 * dx * dy + c11 * dy ** 2) / det
    F = (lam * (1 - lam) * q).max(axis=0)
    contact = F < 1
    sigma = 1 + s / (2 * np.minimum(b[I], b[J]))
    pw_apart = F > sigma ** 2
    print(f"s = {s}: bounding pairs {len(I)}, in contact {contact.sum()}, centre-line list {centre.sum()}, "
          f"centre-line and not PW-scaled-apart {(centre & ~pw_apart).sum()}, PW-scaled alone {(~pw_apart).sum()}, "
          f"dropped by PW among centre-line {(centre & pw_apart).sum()}, contacts dropped (must be 0) {(contact & pw_apart).sum()}")

if __name__ == '__main__':
    for s in map(float, sys.argv[2:]):
        main(sys.argv[1], s)
