"""Text drawing of a re-uploading circuit (any spec), in the spirit of ``qml.draw``."""

from __future__ import annotations

from torch import nn

__all__ = ["draw_circuit"]

_TWO_QUBIT_MARKS = {"cz": ("●", "Z"), "cnot": ("●", "X"), "swap": ("x", "x")}  # (q0, q1)


def _unwrap(net: nn.Module):
    inner = getattr(net, "module", net)
    if not hasattr(inner, "theta"):
        raise ValueError(f"net: expected a ReuploadingPQC or a module wrapping one; got {type(net).__name__}")
    return inner


def draw_circuit(net: nn.Module, *, layers: int | None = None, decimals: int | None = None) -> str:
    """Draw the circuit as text, one line per wire (time left to right).

    Encoding gates show their feature: ``RX[s2]`` is ``RX(atan(lambda * s[2]))``; with ``decimals``
    the trained values appear, ``RX(0.42)`` for ``theta`` and ``RX[1.30*s2]`` for ``lambda``.

    Args:
        net: a ``ReuploadingPQC`` (or a ``QuantumValueModule`` wrapping one).
        layers: draw only the first ``layers`` re-uploading layers (then ``···``); default all.
        decimals: digits of the parameter values; default: gate names only.

    Example:
        >>> print(draw_circuit(ReuploadingPQC(3, 1, "pqc1", 3, 3)))
        0: ──RX──RY──RZ──╭●──────╭Z──RX[s0]──RX──RY──RZ──╭●──────╭Z─┤  <Z>
        1: ──RX──RY──RZ──╰Z──╭●──│───RX[s1]──RX──RY──RZ──╰Z──╭●──│──┤  <Z>
        2: ──RX──RY──RZ──────╰Z──╰●──RX[s2]──RX──RY──RZ──────╰Z──╰●─┤  <Z>
    """
    pqc = _unwrap(net)
    spec = pqc.spec
    n_q, n_layers = spec.n_qubits, spec.n_layers
    shown = n_layers if layers is None else max(0, min(int(layers), n_layers))
    theta = pqc.theta.detach().cpu()
    lam = pqc.input_scale.detach().cpu()
    columns: list[dict[int, str]] = []

    def val(x) -> str:
        return f"{float(x):.{decimals}f}"

    def var(row):
        for k, a in enumerate(spec.variational_axes):
            g = "R" + a.upper()
            columns.append({q: g if decimals is None else f"{g}({val(theta[row, q, k])})" for q in range(n_q)})

    def ent():
        for gate, a, b in spec.entangler:
            lo, hi = min(a, b), max(a, b)
            col = {q: "│" for q in range(lo + 1, hi)}
            mark_a, mark_b = _TWO_QUBIT_MARKS[gate]
            col[lo] = "╭" + (mark_a if lo == a else mark_b)
            col[hi] = "╰" + (mark_b if lo == a else mark_a)
            columns.append(col)

    def enc(l):
        for k in range(spec.n_enc):
            col = {}
            for q in range(n_q):
                g, f = "R" + spec.encoding_axes[q][k].upper(), spec.feature_table[l][q][k]
                col[q] = f"{g}[s{f}]" if decimals is None else f"{g}[{val(lam[l, q, k])}*s{f}]"
            columns.append(col)

    for kind, i in spec.blocks():
        if kind == "enc" and i >= shown:
            columns.append({q: "···" for q in range(n_q)})
            break
        {"var": var, "enc": enc, "ent": lambda _: ent()}[kind](i)

    width = len(str(n_q - 1))
    lines = [f"{q:>{width}}: ─" for q in range(n_q)]
    for col in columns:
        w = max(len(s) for s in col.values())
        for q in range(n_q):
            cell = col.get(q, "")
            if cell == "│":
                cell = "│".ljust(w, "─")
            lines[q] += "─" + cell.ljust(w, "─") + "─"
    ends = {q: "┤" for q in range(n_q)}
    for qubits in spec.readout:
        label = "@".join("Z" for _ in qubits)
        if len(qubits) == 1:
            ends[qubits[0]] = "┤  <Z>"
        else:
            for j, q in enumerate(sorted(qubits)):
                ends[q] = ("┤ ╭" if j == 0 else "┤ ╰" if j == len(qubits) - 1 else "┤ ├") + f"<{label}>"
    return "\n".join(lines[q] + ends[q] for q in range(n_q))
