"""The coefficients of cpp/src/atan2_pair.hpp: P(s) of degree 10 with atan(r) = r + r^3 P(r^2)
for |r| <= tan(pi/8), fitted by Lawson's iteratively weighted least squares (which converges to
the minimax fit) in 60-digit arithmetic, minimising the relative error of atan(r).

    python cpp/tools/atan2_coefficients.py     # about 20 s; needs mpmath (a dependency of sympy)

Prints the largest relative error of atan at the fit nodes and the coefficients as the doubles
nearest to them, lowest power first.
"""

import mpmath as mp

mp.mp.dps = 60
DEGREE, NODES, ITERATIONS = 10, 200, 25
# A little beyond tan(pi/8): the reduction's rounding can put |r| there.
S = (mp.tan(mp.pi / 8) * (1 + mp.mpf("1e-6"))) ** 2


def target(s):
    r = mp.sqrt(s)
    return (mp.atan(r) - r) / r**3


nodes = [S * (1 - mp.cos(mp.pi * (k + 0.5) / NODES)) / 2 for k in range(NODES)]
# The error of atan is r^3 dP, relative to atan(r): weight s / (atan(r) / r).
weight = [s / (mp.atan(mp.sqrt(s)) / mp.sqrt(s)) for s in nodes]
lawson = [mp.mpf(1)] * NODES
for _ in range(ITERATIONS):
    a = mp.matrix(NODES, DEGREE + 1)
    b = mp.matrix(NODES, 1)
    for i, s in enumerate(nodes):
        w = weight[i] * mp.sqrt(lawson[i])
        for j in range(DEGREE + 1):
            a[i, j] = w * s**j
        b[i] = w * target(s)
    coefficients = mp.lu_solve(a.T * a, a.T * b)
    error = [
        abs(weight[i] * (sum(coefficients[j] * s**j for j in range(DEGREE + 1)) - target(s)))
        for i, s in enumerate(nodes)
    ]
    total = sum(lawson[i] * error[i] for i in range(NODES))
    lawson = [lawson[i] * error[i] / total * NODES for i in range(NODES)]
print("largest relative error of atan:", mp.nstr(max(error), 3))
print([float(c) for c in coefficients])
