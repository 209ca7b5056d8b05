"""Text drawing of a re-uploading PQC, in the spirit of ``qml.draw``."""

from __future__ import annotations

from torch import nn

__all__ = ["draw_circuit"]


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
    n_q, n_layers = pqc.n_qubits, pqc.n_layers
    shown = n_layers if layers is None else max(0, min(int(layers), n_layers))
    theta = pqc.theta.detach().cpu()
    lam = pqc.input_scale.detach().cpu()
    columns: list[dict[int, str]] = []

    def val(x) -> str:
        return f"{float(x):.{decimals}f}"

    def par(l):
        for k, g in enumerate(("RX", "RY", "RZ")):
            columns.append({q: g if decimals is None else f"{g}({val(theta[l, q, k])})" for q in range(n_q)})

    def ent():
        pairs = [(q, q + 1) for q in range(n_q - 1)] + ([(n_q - 1, 0)] if n_q > 2 else [])
        for a, b in pairs:
            lo, hi = min(a, b), max(a, b)
            col = {q: "│" for q in range(lo + 1, hi)}
            col[lo] = "╭●" if lo == a else "╭Z"
            col[hi] = "╰Z" if lo == a else "╰●"
            columns.append(col)

    def enc(l):
        if pqc.encoding == "pqc1":
            gates = [[("RX", q)] for q in range(n_q)]
        else:
            nf = pqc.n_features
            gates = [[(g, (3 * q + k) % nf) for k, g in enumerate(("RX", "RY", "RX"))] for q in range(n_q)]
        for k in range(len(gates[0])):
            col = {}
            for q in range(n_q):
                g, f = gates[q][k]
                col[q] = f"{g}[s{f}]" if decimals is None else f"{g}[{val(lam[l, q, k])}*s{f}]"
            columns.append(col)

    par(0)
    ent()
    for l in range(shown):
        enc(l)
        par(l + 1)
        ent()
    if shown < n_layers:
        columns.append({q: "···" for q in range(n_q)})

    width = len(str(n_q - 1))
    lines = [f"{q:>{width}}: ─" for q in range(n_q)]
    for col in columns:
        w = max(len(s) for s in col.values())
        for q in range(n_q):
            cell = col.get(q, "")
            if cell == "│":
                cell = "│".ljust(w, "─")
            lines[q] += "─" + cell.ljust(w, "─") + "─"
    if pqc.readout == "single":
        for q in range(n_q):
            lines[q] += "┤  <Z>" if q < pqc.n_actions else "┤"
    else:
        for q in range(n_q):
            j, r = divmod(q, 2)
            if j < pqc.n_actions:
                lines[q] += ("┤ ╭<Z@Z>" if r == 0 else "┤ ╰<Z@Z>")
            else:
                lines[q] += "┤"
    return "\n".join(lines)
