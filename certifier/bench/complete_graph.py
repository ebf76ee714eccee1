#!/usr/bin/env python3
"""Writes a complete graph K_N scenario for the memory and time figures of the certifier.

Agents sit at 5.62 e_k in R^N, so every pair is 7.95 apart: within r_s = 8, and no
unlisted pair needs a weight. Two parameters on the unit disc; edge e weighs
1 + 0.k t1 (as the memory-guard tests), or, with --perturbed, coefficients that vary edge
by edge (a + b t_i - 0.03 t_j, a in [1, 1.16], b in [0.05, 0.17]).

    complete_graph.py N [--perturbed] > kN.toml
"""
import sys


def main():
    n = int(sys.argv[1])
    perturbed = "--perturbed" in sys.argv[2:]
    out = [f'name = "k{n}{"_perturbed" if perturbed else ""}"', "[model]",
           f"dimension = {n}", "r_a = 0.75", "r_s = 8.0", "r_z = 2.5", "r_c = 0.9375",
           "d_s = 1.875", "epsilon = 0.1", "[uncertainty]", 'parameters = ["t1", "t2"]',
           'constraints = ["1 - t1^2 - t2^2"]', "bounds = [[-1.0, 1.0], [-1.0, 1.0]]",
           "[graph]", "edges = ["]
    e = 0
    for i in range(n):
        for j in range(i + 1, n):
            if perturbed:
                a = 1.0 + 0.01 * ((e * 37) % 17)
                b = 0.05 + 0.01 * ((e * 11) % 13)
                w = f"{a:.2f} + {b:.2f}*t{1 + e % 2} - 0.03*t{2 - e % 2}"
            else:
                w = f"1 + 0.{1 + e % 5}*t{1 + e % 2}"
            out.append(f'  {{ between = [{i + 1}, {j + 1}], weight = "{w}" }},')
            e += 1
    out.append("]")
    out.append("[formation]")
    out.append("edges = [" + ", ".join(f"[{k}, {k + 1}]" for k in range(1, n)) + "]")
    for k in range(n):
        def unit(a):
            return "[" + ", ".join(str(a) if l == k else "0.0" for l in range(n)) + "]"
        out += ["[[agents]]", f"position = {unit(5.621498910433052)}",
                f"velocity = {unit(0.0)}", f"offset = {unit(5.059349019389748)}"]
    out += ["[simulation]", "dt = 0.01", "t_final = 1.0"]
    print("\n".join(out))


if __name__ == "__main__":
    main()
