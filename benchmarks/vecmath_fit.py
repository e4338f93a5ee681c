"""The polynomial of ``vecmath.tanh_fast``'s ``expm1``, fitted offline (issue 15). Not a test.

``python benchmarks/vecmath_fit.py [--degree D]``

``tanh_fast`` computes ``expm1(r) = r + r^2 p(r)`` on the reduced range ``|r| <= ln(2) / 2``.
This script fits ``p`` (degree ``D``, default 9: ``expm1`` of degree 11) by the Remez exchange
algorithm in 60-digit arithmetic (mpmath), minimising the largest *relative* error of
``expm1(r)``: ``max |r^2 (p(r) - q(r)) / expm1(r)|`` with ``q(r) = (expm1(r) - r) / r^2`` the
true function, then rounds the coefficients to doubles and prints them in the form pasted
into ``src/ballbot/fastsim/vecmath.py``, with the error of the rounded polynomial (exact
evaluation of the doubles, 20,001 points plus the extrema) in units of 2^-53. The error of the
function as computed in double arithmetic (the polynomial's roundings, the reduction, the
division) is measured by ``tests/test_fastsim_mathmode.py`` against glibc and by
``--check`` against the 80-bit ``tanh`` of numpy's long double.
"""

from __future__ import annotations

import argparse

import mpmath as mp

mp.mp.dps = 60
R = mp.log(2) / 2  # the reduced range: |r| <= ln 2 / 2 (k = round(2|x| / ln 2))


def q(r: mp.mpf) -> mp.mpf:
    """(expm1(r) - r) / r^2, the function p approximates (1/2 at r = 0)."""
    if r == 0:
        return mp.mpf(1) / 2
    return (mp.expm1(r) - r) / r**2


def weight(r: mp.mpf) -> mp.mpf:
    """The factor from an error of p to the relative error of expm1(r) = r + r^2 p(r)."""
    if r == 0:
        return mp.mpf(0)
    return r**2 / mp.expm1(r)


def poly(c: list, r: mp.mpf) -> mp.mpf:
    return mp.fsum(ck * r**k for k, ck in enumerate(c))


def remez(degree: int, iterations: int = 30, grid: int = 20000) -> tuple[list, mp.mpf]:
    """Coefficients (low order first) and the largest weighted error of the minimax p."""
    n = degree + 2
    # start: Chebyshev extrema (the weight vanishes at 0, so no node sits there)
    xs = [R * mp.cos(mp.pi * (n - 1 - i) / (n - 1)) for i in range(n)]
    xs = [x if abs(x) > R / 1000 else R / (10 * n) for x in xs]
    # an even count: the grid misses r = 0, where the weight (and the error) vanish
    pts = [-R + 2 * R * i / (grid - 1) for i in range(grid)]
    c, err = [], mp.mpf(0)
    for _ in range(iterations):
        a = mp.matrix(n, n)
        b = mp.matrix(n, 1)
        for i, x in enumerate(xs):
            for k in range(degree + 1):
                a[i, k] = x**k
            a[i, degree + 1] = (-1) ** i / weight(x)
            b[i] = q(x)
        sol = mp.lu_solve(a, b)
        c = [sol[k] for k in range(degree + 1)]
        e = [weight(x) * (q(x) - poly(c, x)) for x in pts]
        # the alternating extrema: per run of one sign, the largest
        ext: list[tuple[mp.mpf, mp.mpf]] = []
        for x, v in zip(pts, e, strict=True):
            if ext and mp.sign(v) == mp.sign(ext[-1][1]):
                if abs(v) > abs(ext[-1][1]):
                    ext[-1] = (x, v)
            elif v != 0:
                ext.append((x, v))
        while len(ext) > n:  # drop the smaller end
            ext.pop(0 if abs(ext[0][1]) < abs(ext[-1][1]) else -1)
        err = max(abs(v) for _, v in ext)
        if len(ext) < n:
            break
        xs = [x for x, _ in ext]
    return c, err


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--degree", type=int, default=9, help="degree of p (expm1's is 2 more)")
    args = ap.parse_args()
    c, err = remez(args.degree)
    cd = [float(ck) for ck in c]
    pts = [-R + 2 * R * i / 20000 for i in range(20001)]
    rounded = max(abs(weight(x) * (q(x) - poly([mp.mpf(v) for v in cd], x))) for x in pts)
    ulp = mp.mpf(2) ** -53
    print(f"# degree {args.degree} (expm1: {args.degree + 2}); minimax relative error of "
          f"expm1 {mp.nstr(err / ulp, 4)} x 2^-53, with the coefficients rounded to doubles "
          f"{mp.nstr(rounded / ulp, 4)} x 2^-53")
    for k, v in enumerate(cd):
        print(f"_P{k} = {v!r}")


if __name__ == "__main__":
    main()
