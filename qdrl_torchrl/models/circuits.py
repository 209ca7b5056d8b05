"""Data re-uploading circuits as data: :class:`CircuitSpec`, its presets and their registry.

A spec describes one circuit of the family of Hohenfeld et al. 2024, eq. (6)-(9), on ``Q`` qubits
with ``L`` layers, applied right to left to ``|0...0>``:

.. math::

    U(s) = \\prod_{l=1}^{L} \\big[U_\\text{ent}\\, U_\\text{var}(\\theta_l)\\, U_\\text{enc}(s; \\lambda_{l-1})\\big]
           \\; U_\\text{ent}\\, U_\\text{var}(\\theta_0)

(the initial block ``U_ent U_var(theta_0)`` only with ``initial_block``), read out as
``Q(s, a_j) = <prod_{q in readout[j]} Z_q> w_j``.

* ``U_enc``: on qubit ``q`` the rotations ``R_{axes[q][k]}(act(lambda[l-1,q,k] *
  s[feature_table[l-1][q][k]]))`` for ``k = 0..n_enc-1`` (time order), ``act`` = ``atan`` or
  ``identity``;
* ``U_var``: on every qubit the rotations ``R_{variational_axes[k]}(theta[l,q,k])`` (time order);
* ``U_ent``: the two-qubit Clifford gates of ``entangler`` (``cz``, ``cnot``, ``swap``; for
  ``cnot`` the first qubit is the control), in order.

The parameters are ``theta (L + initial_block, Q, n_var)``, ``input_scale (L, Q, n_enc)``
(all ones and not trained unless ``trainable_input_scale``) and ``output_scale (n_actions,)``.

Presets (see ``docs/MODELS.md`` for their sources): ``pqc1``, ``pqc3`` (the paper's PQC-1 and
PQC-3), ``pqc1_released``, ``pqc3_released`` (the same circuits with the feature wiring of the
paper's released code), ``hea`` (a hardware-efficient ansatz) and ``alltoall`` (all-to-all CZ with
an RY-RZ encoding).  They are the files ``conf/circuit/<name>.yaml`` (shipped in the wheel as
``qdrl_torchrl/conf/circuit``), read once at import: the files are the only definition.
``get_circuit(name, ...)`` builds one; ``register_circuit(name, builder)`` adds one;
:func:`circuit_from_config` builds one from plain fields (a ``conf/circuit/*.yaml``);
:func:`read_circuit_file` reads such a file, naming file, line and key in its errors.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Optional

from qdrl_torchrl.resources import CONF_DIR

__all__ = [
    "CircuitSpec",
    "CircuitFields",
    "ACTIVATIONS",
    "AXES",
    "ENTANGLER_GATES",
    "ENTANGLER_PRESETS",
    "FEATURE_RULES",
    "READOUT_PRESETS",
    "entangler_gates",
    "feature_table",
    "check_readout",
    "readout_qubits",
    "released_feature_table",
    "check_readout_fits",
    "check_layers",
    "circuit_from_config",
    "preset_fields",
    "read_circuit_file",
    "circuit_names",
    "get_circuit",
    "register_circuit",
]

AXES = ("x", "y", "z")
ACTIVATIONS = ("atan", "identity")
ENTANGLER_GATES = ("cz", "cnot", "swap")
ENTANGLER_PRESETS = ("ring", "chain", "all_to_all", "none")
FEATURE_RULES = ("qubit", "cyclic", "released_qubit", "released_cyclic")
READOUT_PRESETS = ("single", "pairs")
MAX_LAYERS = 200  # re-uploading layers of one circuit


def check_layers(n_layers) -> int:
    """The one rule of a circuit's depth: an int in ``1..MAX_LAYERS`` (ValueError otherwise)."""
    if isinstance(n_layers, bool) or not isinstance(n_layers, int) or not 1 <= n_layers <= MAX_LAYERS:
        raise ValueError(f"n_layers: expected an int in 1..{MAX_LAYERS}; got {n_layers!r}")
    return n_layers


def _int(name: str, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"{name}: expected an int >= {minimum}; got {value!r}")
    return value


def _axes(name: str, value) -> str:
    if not isinstance(value, str) or any(a not in AXES for a in value):
        raise ValueError(f"{name}: expected a string of rotation axes from {AXES}; got {value!r}")
    return value


@dataclass(frozen=True)
class CircuitSpec:
    """One data re-uploading circuit (see the module docstring for the maths).

    Args:
        n_qubits: ``Q >= 1``.
        n_layers: ``L >= 1`` re-uploading layers.
        n_features: length of an observation.
        encoding_axes: per qubit, the axes of its encoding rotations in time order (``"x"`` for
            PQC-1, ``"xyx"`` for PQC-3); every qubit has the same number ``n_enc >= 1``.
        feature_table: ``(L, Q, n_enc)`` nested integers: gate ``(l, q, k)`` reads feature
            ``feature_table[l-1][q][k]``, scaled by ``input_scale[l-1, q, k]``.
        variational_axes: axes of every qubit's variational rotations in time order (``"xyz"``).
        entangler: ``(gate, q0, q1)`` triples, gate in ``cz``, ``cnot`` (``q0`` controls),
            ``swap``; applied in order; may be empty.
        readout: per action, the qubits whose ``Z`` product is measured (``((0,), (1,), (2,))``).
        initial_block: whether ``U_ent U_var(theta_0)`` comes first (the paper's layer 0).
        activation: ``"atan"`` (the paper) or ``"identity"``, applied to ``lambda * s``.
        trainable_input_scale: train ``input_scale`` (else it stays all ones).
        name: the label of runs and summaries (``"pqc1"``, ``"hea"``, ...).

    Lists are accepted and stored as tuples (a spec is hashable and compares by value).

    Example:
        >>> spec = get_circuit("hea", n_qubits=3, n_layers=20, n_features=3, n_actions=3)
        >>> spec.shapes()["theta"], spec.n_parameters()
        ((21, 3, 2), 189)
    """

    n_qubits: int
    n_layers: int
    n_features: int
    encoding_axes: tuple[str, ...]
    feature_table: tuple[tuple[tuple[int, ...], ...], ...]
    variational_axes: str = "xyz"
    entangler: tuple[tuple[str, int, int], ...] = ()
    readout: tuple[tuple[int, ...], ...] = ((0,),)
    initial_block: bool = True
    activation: str = "atan"
    trainable_input_scale: bool = True
    name: str = "custom"

    def __post_init__(self):
        q = _int("n_qubits", self.n_qubits, 1)
        n_l = check_layers(self.n_layers)
        n_f = _int("n_features", self.n_features, 1)
        enc = self.encoding_axes
        if isinstance(enc, str) or not isinstance(enc, Sequence) or len(enc) != q:
            raise ValueError(f"encoding_axes: expected {q} strings of axes (one per qubit); got {enc!r}")
        enc = tuple(_axes(f"encoding_axes[{i}]", a) for i, a in enumerate(enc))
        n_enc = len(enc[0])
        if n_enc < 1 or any(len(a) != n_enc for a in enc):
            raise ValueError(
                f"encoding_axes: expected the same number (>= 1) of axes on every qubit; got {enc!r}"
            )
        table = _nested_tuple(self.feature_table)
        shape = _shape(table)
        if shape != (n_l, q, n_enc):
            raise ValueError(f"feature_table: expected shape {(n_l, q, n_enc)}; got {shape}")
        bad = [f for f in itertools.chain.from_iterable(itertools.chain.from_iterable(table))
               if isinstance(f, bool) or not isinstance(f, int) or not 0 <= f < n_f]
        if bad:
            raise ValueError(f"feature_table: expected feature indices in [0, {n_f}); got {bad[0]!r}")
        var = _axes("variational_axes", self.variational_axes)
        ent = tuple(tuple(g) for g in self.entangler)
        for g in ent:
            if (len(g) != 3 or g[0] not in ENTANGLER_GATES
                    or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < q for i in g[1:])
                    or g[1] == g[2]):
                raise ValueError(
                    f"entangler: expected (gate, q0, q1) with gate in {ENTANGLER_GATES} and two "
                    f"different qubits in [0, {q}); got {g!r}"
                )
        readout = tuple(tuple(r) for r in self.readout)
        if not readout:
            raise ValueError("readout: expected one list of qubits per action (>= 1 action); got none")
        for r in readout:
            if (not r or len(set(r)) != len(r)
                    or any(isinstance(i, bool) or not isinstance(i, int) or not 0 <= i < q for i in r)):
                raise ValueError(
                    f"readout: expected per action a list of distinct qubits in [0, {q}); got {list(r)!r}"
                )
        if self.activation not in ACTIVATIONS:
            raise ValueError(f"activation: expected one of {ACTIVATIONS}; got {self.activation!r}")
        for flag in ("initial_block", "trainable_input_scale"):
            if not isinstance(getattr(self, flag), bool):
                raise ValueError(f"{flag}: expected true or false; got {getattr(self, flag)!r}")
        if not isinstance(self.name, str) or not re.fullmatch(r"[A-Za-z0-9_]+", self.name):
            raise ValueError(f"name: expected letters, digits and _ (it names run directories); got {self.name!r}")
        object.__setattr__(self, "encoding_axes", enc)
        object.__setattr__(self, "feature_table", table)
        object.__setattr__(self, "entangler", tuple((str(g), int(a), int(b)) for g, a, b in ent))
        object.__setattr__(self, "readout", readout)

    # ----------------------------------------------------------------------------------------
    @property
    def n_enc(self) -> int:
        """Encoding rotations per qubit and layer."""
        return len(self.encoding_axes[0])

    @property
    def n_var(self) -> int:
        """Variational rotations per qubit and block."""
        return len(self.variational_axes)

    @property
    def n_actions(self) -> int:
        """Number of Q-values (readout observables)."""
        return len(self.readout)

    @property
    def size(self) -> str:
        """The size label of runs and summaries, ``"L<n_layers>"``."""
        return f"L{self.n_layers}"

    def shapes(self) -> dict[str, tuple[int, ...]]:
        """Shapes of ``theta``, ``input_scale`` and ``output_scale``."""
        q, n_l = self.n_qubits, self.n_layers
        return {
            "theta": (n_l + int(self.initial_block), q, self.n_var),
            "input_scale": (n_l, q, self.n_enc),
            "output_scale": (self.n_actions,),
        }

    def n_parameters(self) -> int:
        """Number of trainable scalars (``input_scale`` only when trainable)."""
        shapes = self.shapes()
        if not self.trainable_input_scale:
            del shapes["input_scale"]
        return sum(math.prod(s) for s in shapes.values())

    def layer_constant_features(self) -> tuple[tuple[int, ...], ...] | None:
        """The ``(Q, n_enc)`` feature table if every layer reads the same features, else None."""
        first = self.feature_table[0]
        return first if all(t == first for t in self.feature_table) else None

    def blocks(self) -> list[tuple[str, int]]:
        """The circuit's blocks in time order: ``("var", theta_row)``, ``("enc", l - 1)`` (the
        encoding of layer ``l``, the index into ``feature_table`` and ``input_scale``) and
        ``("ent", -1)``.  Every consumer (simulators aside) walks this list."""
        out: list[tuple[str, int]] = []
        if self.initial_block:
            out += [("var", 0), ("ent", -1)]
        for l in range(self.n_layers):
            out += [("enc", l), ("var", l + int(self.initial_block)), ("ent", -1)]
        return out

    def to_config(self) -> dict:
        """The spec as plain fields (lists), e.g. for a YAML file; ``CircuitSpec(**d)`` inverts it."""
        return {
            "name": self.name, "n_qubits": self.n_qubits, "n_layers": self.n_layers,
            "n_features": self.n_features, "encoding_axes": list(self.encoding_axes),
            "feature_table": [[list(k) for k in q] for q in self.feature_table],
            "variational_axes": self.variational_axes,
            "entangler": [list(g) for g in self.entangler],
            "readout": [list(r) for r in self.readout], "initial_block": self.initial_block,
            "activation": self.activation, "trainable_input_scale": self.trainable_input_scale,
        }


def _nested_tuple(x):
    if isinstance(x, (str, bytes)) or not isinstance(x, Sequence):
        return x
    return tuple(_nested_tuple(v) for v in x)


def _shape(x) -> tuple[int, ...]:
    if not isinstance(x, tuple):
        return ()
    inner = {_shape(v) for v in x}
    if len(inner) != 1:
        return (len(x), -1) if x else (0,)
    return (len(x), *inner.pop())


# --------------------------------------------------------------------------------------------
# building blocks
# --------------------------------------------------------------------------------------------


def entangler_gates(preset: str, n_qubits: int, gate: str = "cz") -> tuple[tuple[str, int, int], ...]:
    """Gates of an entangler preset: ``ring`` ((0,1), ..., (Q-2,Q-1) and, for Q > 2, (Q-1,0)),
    ``chain`` (the ring without its closing gate), ``all_to_all`` (every pair (i, j), i < j, in
    lexicographic order) or ``none``."""
    if preset not in ENTANGLER_PRESETS:
        raise ValueError(f"entangler: expected one of {ENTANGLER_PRESETS} or a list of gates; got {preset!r}")
    if gate not in ENTANGLER_GATES:
        raise ValueError(f"entangler_gate: expected one of {ENTANGLER_GATES}; got {gate!r}")
    q = n_qubits
    pairs = {
        "ring": [(i, i + 1) for i in range(q - 1)] + ([(q - 1, 0)] if q > 2 else []),
        "chain": [(i, i + 1) for i in range(q - 1)],
        "all_to_all": list(itertools.combinations(range(q), 2)),
        "none": [],
    }[preset]
    return tuple((gate, a, b) for a, b in pairs)


def check_readout(readout):
    """The one rule of a readout's form, before the world's sizes are known (``config.to_config``
    applies it to ``arch.readout``; :func:`readout_qubits` to its argument): a preset of
    :data:`READOUT_PRESETS`, or per action a non-empty list of qubit numbers."""
    if isinstance(readout, str):
        if readout in READOUT_PRESETS:
            return readout
    elif (isinstance(readout, (list, tuple)) and readout and all(
            isinstance(r, (list, tuple)) and r and all(isinstance(q, int) and not isinstance(q, bool) and q >= 0
                                                       for q in r) for r in readout)):
        return readout
    raise ValueError(f"readout: expected {' or '.join(READOUT_PRESETS)} or per action a non-empty list of qubit "
                     f"numbers, e.g. [[0,1],[2],[1,2]]; got {readout!r}")


def readout_qubits(preset, n_actions: int) -> tuple[tuple[int, ...], ...]:
    """``single``: ``<Z_j>`` per action; ``pairs`` (the CartPole baseline): ``<Z_2j Z_2j+1>``;
    or a list of qubit lists, one per action (``[[0, 1], [2], [1, 2]]``: ``<Z_0 Z_1>``, ``<Z_2>``,
    ``<Z_1 Z_2>``), returned as tuples (the spec checks the qubits)."""
    check_readout(preset)
    if not isinstance(preset, str):
        lists = [list(r) for r in preset]
        if len(lists) != n_actions:
            raise ValueError(f"readout: expected {n_actions} qubit lists (one per action); got {len(lists)}")
        return tuple(tuple(r) for r in lists)
    if preset == "single":
        return tuple((j,) for j in range(n_actions))
    return tuple((2 * j, 2 * j + 1) for j in range(n_actions))  # pairs


def check_readout_fits(readout, n_qubits: int, preset: str | None = None) -> None:
    """Refuse a readout that measures a qubit the circuit does not have."""
    if all(0 <= q < n_qubits for r in readout for q in r):
        return
    if preset is not None:
        per_action = max(len(r) for r in readout)
        raise ValueError(
            f"n_actions: expected <= {n_qubits // per_action} for {n_qubits} qubits and readout "
            f"{preset!r}; got {len(readout)}"
        )
    raise ValueError(f"readout: expected qubits in [0, {n_qubits}); got {[list(r) for r in readout]}")


def _released_slot_permutation(n_qubits: int, n_layers: int, n_enc: int) -> list[int]:
    """``r(r(j))`` for every encoding slot ``j`` (see :func:`released_feature_table`)."""
    symbols = [f"in_train_{q}_{l}_{k}" for l in range(1, n_layers + 1)
               for q in range(n_qubits) for k in range(n_enc)]
    rank = {s: i for i, s in enumerate(sorted(symbols))}  # every in_train_ sorts before train_
    r = [rank[s] for s in symbols]
    return [r[r[j]] for j in range(len(symbols))]


def feature_table(rule: str, n_qubits: int, n_layers: int, n_enc: int, n_features: int):
    """A ``(L, Q, n_enc)`` feature table by rule: gate ``(l, q, k)`` reads

    * ``qubit``: ``q mod F`` (PQC-1: one feature per qubit);
    * ``cyclic``: ``(n_enc q + k) mod F`` (PQC-3: with ``n_enc = F = 3`` each qubit reads all);
    * ``released_qubit`` / ``released_cyclic``: what the paper's released code fed the gates of
      these circuits (:func:`released_feature_table`).
    """
    if rule not in FEATURE_RULES:
        raise ValueError(f"features: expected one of {FEATURE_RULES} or a nested list; got {rule!r}")
    if rule.startswith("released_"):
        return released_feature_table(n_qubits, n_layers, n_enc, n_features)
    if rule == "qubit":
        row = tuple(tuple(q % n_features for _ in range(n_enc)) for q in range(n_qubits))
    else:
        row = tuple(tuple((n_enc * q + k) % n_features for k in range(n_enc)) for q in range(n_qubits))
    return (row,) * n_layers


def released_feature_table(n_qubits: int, n_layers: int, n_enc: int, n_features: int):
    """The feature each encoding gate read in the paper's released TensorFlow Quantum code.

    The code named the encoding symbols ``in_train_{q}_{l}_{k}`` and listed their values by
    layer, qubit, gate (slot ``j`` holds ``atan(lambda_j s[j mod F])``); the framework binds
    values in string-sorted symbol order and the code gathered them with the inverse of the
    permutation it needed, so the gate of slot ``j`` received slot ``r(r(j))``, ``r(j)`` being
    the rank of its symbol among the sorted ones (layer ``"10"`` sorts before ``"2"``).  The
    relabelled trainable angles and scales are a harmless permutation; the feature read,
    ``r(r(j)) mod F``, is what this table records.  For PQC-1 (``n_enc = 1``, ``F = Q``) slot
    ``j`` of gate ``(l, q)`` is ``(l-1) Q + q``; for PQC-3 (``n_enc = 3``) ``((l-1) Q + q) 3 + k``,
    whose ``j mod F`` is the faithful ``cyclic`` rule.
    """
    rr = _released_slot_permutation(n_qubits, n_layers, n_enc)
    it = iter(rr)
    return tuple(
        tuple(tuple(next(it) % n_features for _ in range(n_enc)) for _ in range(n_qubits))
        for _ in range(n_layers)
    )


@dataclass
class CircuitFields:
    """The plain fields of a ``conf/circuit/*.yaml`` file (the config schema's ``circuit``
    section); :func:`circuit_from_config` turns them into a spec sized for a world."""

    name: str = "???"               # the run label (letters, digits, _)
    encoding: Any = "???"           # axes per qubit: one string for all, or one per qubit
    n_qubits: Optional[int] = None  # null: one qubit per feature
    features: Any = "qubit"         # a FEATURE_RULES rule or an (L, Q, n_enc) nested list
    activation: str = "atan"        # atan | identity
    trainable_input_scale: bool = True  # train input_scale (else it stays all ones)
    variational: str = "xyz"        # axes of every qubit's variational block
    entangler: Any = "ring"         # an ENTANGLER_PRESETS name or a list of [gate, q0, q1]
    entangler_gate: str = "cz"      # cz | cnot | swap (for a preset entangler)
    initial_block: bool = True      # U_ent U_var(theta_0) first (the paper's layer 0)


def circuit_from_config(
    fields: Mapping, *, n_qubits: int | None = None, n_layers: int, n_features: int, n_actions: int
) -> CircuitSpec:
    """A spec from plain fields (a ``conf/circuit/*.yaml`` file), sized for a world.

    Fields (all optional but ``name`` and ``encoding``; see :class:`CircuitFields`)::

        name: hea                 # the run label
        n_qubits: null            # null: one qubit per feature
        encoding: y               # axes per qubit: one string for all, or one per qubit
        features: qubit           # qubit | cyclic | released_qubit | released_cyclic | (L, Q, n_enc) list
        activation: atan          # atan | identity
        trainable_input_scale: true
        variational: yz           # axes of every qubit's variational block
        entangler: chain          # ring | chain | all_to_all | none | list of [gate, q0, q1]
        entangler_gate: cnot      # cz | cnot | swap (for a preset entangler)
        initial_block: true

    and, from Python, ``readout`` (``single`` | ``pairs`` | a list of qubit lists, one per
    action; in a training config the readout is ``arch.readout``).  ``n_qubits``, if given,
    overrides the fields'.  Unknown fields are refused.
    """
    known = {f.name for f in dataclasses.fields(CircuitFields)} | {"readout"}
    unknown = sorted(set(fields) - known)
    if unknown:
        raise ValueError(f"circuit: expected fields from {sorted(known)}; got unknown {unknown}")
    f = {**dataclasses.asdict(CircuitFields()), "readout": "single", **fields}
    if f["name"] == "???" or f["encoding"] == "???":
        raise ValueError(f"circuit: expected at least the fields name and encoding; got {sorted(fields)}")
    n_features = _int("n_features", n_features, 1)
    n_actions = _int("n_actions", n_actions, 1)
    if n_qubits is None:  # null in the fields: one qubit per feature (0 is refused, not the default)
        n_qubits = n_features if f["n_qubits"] is None else f["n_qubits"]
    n_qubits = _int("n_qubits", n_qubits, 1)
    n_layers = check_layers(n_layers)
    enc = f["encoding"]
    enc = (enc,) * n_qubits if isinstance(enc, str) else tuple(enc)
    n_enc = len(enc[0]) if enc and isinstance(enc[0], str) else 0
    features = f["features"]
    if isinstance(features, str):
        features = feature_table(features, n_qubits, n_layers, max(n_enc, 1), n_features)
    entangler = f["entangler"]
    if isinstance(entangler, str):
        entangler = entangler_gates(entangler, n_qubits, f["entangler_gate"])
    readout = f["readout"]
    preset = readout if isinstance(readout, str) else None
    readout = readout_qubits(readout, n_actions)
    check_readout_fits(readout, n_qubits, preset)
    return CircuitSpec(
        n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, encoding_axes=enc,
        feature_table=features, variational_axes=f["variational"], entangler=entangler,
        readout=readout, initial_block=f["initial_block"], activation=f["activation"],
        trainable_input_scale=f["trainable_input_scale"], name=f["name"],
    )


# --------------------------------------------------------------------------------------------
# presets and registry
# --------------------------------------------------------------------------------------------

Builder = Callable[..., CircuitSpec]
_REGISTRY: dict[str, Builder] = {}


def register_circuit(name: str, builder: Builder) -> None:
    """Register ``builder(*, n_qubits, n_layers, n_features, n_actions) -> CircuitSpec`` under
    ``name`` (``n_qubits`` may be None: the builder's default).  Registering a name twice is an
    error."""
    if not isinstance(name, str) or not name:
        raise ValueError(f"name: expected a non-empty string; got {name!r}")
    if name in _REGISTRY:
        raise ValueError(f"name: expected a new circuit name; got {name!r}, already registered")
    if not callable(builder):
        raise ValueError(f"builder: expected a callable returning a CircuitSpec; got {builder!r}")
    _REGISTRY[name] = builder


def circuit_names() -> tuple[str, ...]:
    """Registered circuit names."""
    return tuple(_REGISTRY)


def get_circuit(
    name: str, *, n_qubits: int | None = None, n_layers: int, n_features: int, n_actions: int
) -> CircuitSpec:
    """The registered circuit ``name`` sized for a world (``n_qubits`` None: one per feature).

    Example:
        >>> get_circuit("pqc1", n_layers=36, n_features=3, n_actions=3).n_parameters()
        444
    """
    if name not in _REGISTRY:
        raise ValueError(f"circuit: expected one of {circuit_names()}; got {name!r}")
    spec = _REGISTRY[name](n_qubits=n_qubits, n_layers=n_layers, n_features=n_features, n_actions=n_actions)
    if not isinstance(spec, CircuitSpec):
        raise ValueError(f"circuit {name!r}: expected its builder to return a CircuitSpec; got {type(spec).__name__}")
    return spec


def _preset_builder(fields: dict) -> Builder:
    def build(*, n_qubits=None, n_layers, n_features, n_actions):
        return circuit_from_config(fields, n_qubits=n_qubits, n_layers=n_layers,
                                   n_features=n_features, n_actions=n_actions)
    return build


def read_circuit_file(path) -> dict:
    """The fields of one circuit file (``conf/circuit/<name>.yaml`` or a file of your own), checked
    as text: a YAML error or an unknown key names the file, the line and the key
    (``my.yaml:3: unknown key 'encodng' (did you mean 'encoding'?)``)."""
    import difflib
    from pathlib import Path

    import yaml

    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"{path}: cannot read the circuit file ({exc})") from None
    try:
        root = yaml.compose(text)
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{path}:{mark.line + 1}" if mark is not None else str(path)
        raise ValueError(f"{where}: not valid YAML ({exc.problem or exc.context}); expected key: value "
                         "lines (see conf/circuit/hea.yaml)") from None
    if root is None or not isinstance(root, yaml.MappingNode):
        raise ValueError(f"{path}: expected key: value lines (the circuit's fields); got no mapping")
    known = [f.name for f in dataclasses.fields(CircuitFields)]
    for key_node, _ in root.value:
        key = key_node.value
        if key not in known:
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f"did you mean {close[0]!r}?" if close else f"expected one of {', '.join(known)}"
            raise ValueError(f"{path}:{key_node.start_mark.line + 1}: unknown key {key!r} in a circuit file; {hint}")
    fields = yaml.safe_load(text)
    for key in ("name", "encoding"):
        if key not in fields:
            raise ValueError(f"{path}: the circuit file has no {key!r}; expected at least name and encoding")
    return fields


def _preset_order(name: str) -> tuple:
    """The paper's circuits first (pqc1, pqc3), then their variants, then the others by name."""
    return (0 if re.fullmatch(r"pqc\d+", name) else 1 if name.startswith("pqc") else 2, name)


def preset_fields() -> dict[str, dict]:
    """The presets' plain fields by name, read from the package's ``conf/circuit/*.yaml``."""
    files = sorted((CONF_DIR / "circuit").glob("*.yaml"), key=lambda p: _preset_order(p.stem))
    presets = {}
    for path in files:
        fields = read_circuit_file(path)
        if fields["name"] != path.stem:
            raise ValueError(f"{path}: name {fields['name']!r}; expected the file's name {path.stem!r}")
        presets[path.stem] = fields
    return presets


for _name, _fields in preset_fields().items():
    register_circuit(_name, _preset_builder(_fields))
