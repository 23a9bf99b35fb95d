"""The polynomials of cpp/src/atan2_pair.hpp and cpp/src/sincos_pair.hpp, fitted by Lawson's
iteratively weighted least squares (which converges to the minimax fit) in 60-digit arithmetic,
each minimising the relative error of the function it serves:

- atan(r) = r + r^3 P(r^2) for |r| <= tan(pi/8), P of degree 10;
- sin(r) = r + r^3 S(r^2) and cos(r) = 1 - r^2/2 + r^4 C(r^2) for |r| <= pi/4, S and C of degree 5;
- pi/2 as three pieces for the reduction of sincos_pair: two of 33 bits (their products with
  any |n| <= 2^20 are exact doubles) and the double nearest to the rest.

    python cpp/tools/polynomial_coefficients.py     # about a minute; needs mpmath (a dependency of sympy)

Prints per fit the largest relative error at the fit nodes and the coefficients as the doubles
nearest to them, lowest power first.
"""

import mpmath as mp

mp.mp.dps = 60
NODES, ITERATIONS = 200, 25
# A little beyond each interval: the reductions' rounding can put |r| there.
MARGIN = 1 + mp.mpf("1e-6")


def lawson_fit(target, weight, upper, degree):
    """Coefficients c (lowest power first) minimising max |weight(s) (sum c_j s^j - target(s))|
    on [0, upper], and that maximum."""
    nodes = [upper * (1 - mp.cos(mp.pi * (k + 0.5) / NODES)) / 2 for k in range(NODES)]
    lawson = [mp.mpf(1)] * NODES
    for _ in range(ITERATIONS):
        a = mp.matrix(NODES, degree + 1)
        b = mp.matrix(NODES, 1)
        for i, s in enumerate(nodes):
            w = weight(s) * mp.sqrt(lawson[i])
            for j in range(degree + 1):
                a[i, j] = w * s**j
            b[i] = w * target(s)
        coefficients = mp.lu_solve(a.T * a, a.T * b)
        error = [abs(weight(s) * (sum(coefficients[j] * s**j for j in range(degree + 1)) - target(s))) for s in nodes]
        total = sum(lawson[i] * error[i] for i in range(NODES))
        lawson = [lawson[i] * error[i] / total * NODES for i in range(NODES)]
    return coefficients, max(error)


def report(name, target, weight, upper, degree):
    coefficients, error = lawson_fit(target, weight, upper, degree)
    print(f"{name}: largest relative error {mp.nstr(error, 3)}")
    print([float(c) for c in coefficients])


def pieces_of_half_pi():
    """pi/2 = p1 + p2 + p3 + O(2^-119): p1, p2 of 33 significant bits, p3 the nearest double."""
    rest, pieces = mp.pi / 2, []
    for _ in range(2):
        exponent = mp.floor(mp.log(rest, 2)) - 32  # 33 bits from the leading one down
        piece = mp.floor(rest / mp.mpf(2) ** exponent) * mp.mpf(2) ** exponent
        pieces.append(piece)
        rest -= piece
    pieces.append(rest)
    return [float(p) for p in pieces]


# The error of atan is r^3 dP, relative to atan(r): weight s / (atan(r) / r); likewise for sin
# (r^3 dS against sin r) and cos (r^4 dC against cos r).
report(
    "atan",
    lambda s: (mp.atan(mp.sqrt(s)) - mp.sqrt(s)) / mp.sqrt(s) ** 3,
    lambda s: s / (mp.atan(mp.sqrt(s)) / mp.sqrt(s)),
    (mp.tan(mp.pi / 8) * MARGIN) ** 2,
    10,
)
report(
    "sin",
    lambda s: (mp.sin(mp.sqrt(s)) - mp.sqrt(s)) / mp.sqrt(s) ** 3,
    lambda s: s / (mp.sin(mp.sqrt(s)) / mp.sqrt(s)),
    (mp.pi / 4 * MARGIN) ** 2,
    5,
)
report(
    "cos",
    lambda s: (mp.cos(mp.sqrt(s)) - 1 + s / 2) / s**2,
    lambda s: s**2 / mp.cos(mp.sqrt(s)),
    (mp.pi / 4 * MARGIN) ** 2,
    5,
)
print("pi/2 in pieces:", pieces_of_half_pi())
