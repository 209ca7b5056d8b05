"""Published numbers of Hohenfeld et al., IEEE Access 2024, transcribed for side-by-side comparison.

Never used to produce our own results; only to put the paper's value beside ours. Every constant
names the table of the paper's LaTeX source (``shared/paper/000_381c174e3e37a822.txt``) it was
copied from.

Conventions read off the numbers (checked by recomputation):

* Tables res3/res4/res5 report the *population* standard deviation (``ddof=0``, NumPy's default):
  e.g. NN (16;8) in 3x3 prints 4,921 in Table res3, and 4,921 * sqrt(20/19) = 5,049 is what
  Table scaling prints for the same 20 runs.
* Table scaling uses the *sample* std (``ddof=1``) for its NN rows but copies the res-table std
  (``ddof=0``) for its PQC rows; it also prints 25,757 for PQC-3 L=24 in 5x5 where Table res5 gives
  27,575 (a transposition typo), and its std 4,315 for NN (64;32) in 4x4 is the
  ddof=1 std of the (64;64) row of Table res4 (4,205 * sqrt(20/19)), not of (64;32) (5,543). The
  comparisons therefore use the res tables;
  :data:`SCALING_PRINTED` keeps Table scaling as printed, for reference only.
* Unsolved runs count as 50,000 steps (max and median of 50,000 in the tables show it).
"""
from __future__ import annotations

import pandas as pd

__all__ = [
    "RES_TABLES",
    "SCALING_CONFIGS",
    "SCALING_PRINTED",
    "PAPER_BUDGET",
    "PAPER_BUDGETS",
    "CLAIM_PAIRS",
    "DYN_STATS",
    "WALLCLOCK_S_PER_1K",
    "res_table",
    "dyn_stats_table",
    "wallclock_table",
]

STEP_COLUMNS = ("n_solved", "n_runs", "mean", "median", "min", "max", "std")

# (arch, size_label, params, n_solved, n_runs, mean, median, min, max, std)
# Table res3 (3x3 world)
_RES3 = [
    ("nn", "(8;8)", 131, 17, 20, 29390, 26800, 18200, 50000, 9558),
    ("nn", "(16;8)", 227, 20, 20, 21075, 20500, 13700, 33200, 4921),
    ("nn", "(16;16)", 387, 20, 20, 16405, 16800, 10500, 21900, 3049),
    ("nn", "(32;16)", 707, 20, 20, 14620, 14650, 8900, 20000, 2853),
    ("nn", "(32;32)", 1283, 20, 20, 12625, 12400, 8700, 17000, 2143),
    ("nn", "(64;32)", 2435, 20, 20, 10635, 10250, 7000, 14100, 2231),
    ("nn", "(64;64)", 4611, 19, 20, 12790, 10100, 6700, 50000, 10200),
    ("nn", "(128;64)", 8963, 20, 20, 11535, 9700, 6800, 47600, 8414),
    ("nn", "(128;128)", 17411, 20, 20, 8885, 8650, 5800, 11900, 1746),
    ("nn", "(256;128)", 34307, 20, 20, 7495, 7550, 5200, 9800, 1324),
    ("pqc1", "L=12", 156, 20, 20, 24670, 25200, 13400, 31800, 4034),
    ("pqc1", "L=15", 192, 20, 20, 18620, 18800, 9000, 24000, 3402),
    ("pqc1", "L=18", 228, 20, 20, 19345, 19250, 14900, 24000, 2308),
    ("pqc1", "L=21", 264, 20, 20, 15905, 16900, 5700, 22600, 4600),
    ("pqc1", "L=24", 300, 20, 20, 15350, 14750, 10000, 20700, 3136),
    ("pqc1", "L=27", 336, 20, 20, 11365, 11800, 4200, 17000, 3692),
    ("pqc1", "L=30", 372, 20, 20, 10245, 11100, 4100, 15800, 3383),
    ("pqc1", "L=33", 408, 20, 20, 10220, 10450, 1700, 20200, 4427),
    ("pqc1", "L=36", 444, 20, 20, 9150, 9350, 2000, 16500, 3746),
    ("pqc1", "L=39", 480, 20, 20, 10060, 10050, 4800, 13900, 2905),
    ("pqc3", "L=8", 156, 20, 20, 20270, 20000, 14300, 26300, 3608),
    ("pqc3", "L=10", 192, 20, 20, 14930, 16750, 3900, 22900, 5231),
    ("pqc3", "L=12", 228, 20, 20, 16530, 15850, 7100, 25000, 4155),
    ("pqc3", "L=14", 264, 20, 20, 10995, 11750, 2600, 22100, 5188),
    ("pqc3", "L=16", 300, 20, 20, 9300, 8750, 1200, 20600, 4175),
    ("pqc3", "L=18", 336, 20, 20, 10385, 9450, 2600, 19300, 4553),
    ("pqc3", "L=20", 372, 20, 20, 10390, 10400, 1800, 18000, 4164),
    ("pqc3", "L=22", 408, 20, 20, 9490, 8400, 2300, 20300, 5181),
    ("pqc3", "L=24", 444, 20, 20, 6850, 6650, 1700, 12800, 3146),
    ("pqc3", "L=26", 480, 20, 20, 9515, 8800, 4400, 15300, 3347),
]

# Table res4 (4x4 world)
_RES4 = [
    ("nn", "(8;8)", 131, 16, 20, 37315, 37050, 19600, 50000, 9329),
    ("nn", "(16;8)", 227, 17, 20, 35910, 34650, 23700, 50000, 7477),
    ("nn", "(16;16)", 387, 17, 20, 24565, 23350, 900, 50000, 13387),
    ("nn", "(32;16)", 707, 17, 20, 28060, 25100, 7200, 50000, 11359),
    ("nn", "(32;32)", 1283, 16, 20, 24315, 19800, 7200, 50000, 13548),
    ("nn", "(64;32)", 2435, 20, 20, 15055, 16550, 6300, 28300, 5543),
    ("nn", "(64;64)", 4611, 20, 20, 14740, 15050, 6900, 22200, 4205),
    ("nn", "(128;64)", 8963, 19, 20, 18370, 15000, 5400, 50000, 11092),
    ("nn", "(128;128)", 17411, 20, 20, 12270, 11900, 5700, 20000, 3930),
    ("nn", "(256;128)", 34307, 20, 20, 11480, 12000, 4400, 18900, 3800),
    ("pqc1", "L=12", 156, 18, 20, 41395, 42400, 28700, 50000, 5260),
    ("pqc1", "L=15", 192, 20, 20, 29905, 31700, 9300, 46100, 9254),
    ("pqc1", "L=18", 228, 20, 20, 27055, 30950, 2400, 39500, 11105),
    ("pqc1", "L=21", 264, 20, 20, 24815, 26750, 4000, 36000, 8303),
    ("pqc1", "L=24", 300, 20, 20, 27795, 27250, 22200, 36000, 3913),
    ("pqc1", "L=27", 336, 20, 20, 22355, 24400, 11800, 31700, 6131),
    ("pqc1", "L=30", 372, 20, 20, 20560, 21600, 4800, 30700, 6542),
    ("pqc1", "L=33", 408, 20, 20, 20135, 20750, 4400, 29900, 5640),
    ("pqc1", "L=36", 444, 20, 20, 17705, 18800, 7000, 26000, 4678),
    ("pqc1", "L=39", 480, 20, 20, 16880, 18600, 3400, 29300, 7288),
    ("pqc3", "L=8", 156, 20, 20, 30155, 32900, 8100, 41300, 9654),
    ("pqc3", "L=10", 192, 20, 20, 25990, 28700, 8800, 39900, 8469),
    ("pqc3", "L=12", 228, 20, 20, 21525, 23800, 3500, 31900, 8074),
    ("pqc3", "L=14", 264, 20, 20, 19695, 20750, 2700, 29900, 7103),
    ("pqc3", "L=16", 300, 20, 20, 20170, 21950, 4300, 28300, 5984),
    ("pqc3", "L=18", 336, 20, 20, 19015, 20950, 4400, 26700, 5891),
    ("pqc3", "L=20", 372, 20, 20, 18795, 19700, 6000, 24500, 4346),
    ("pqc3", "L=22", 408, 20, 20, 17065, 17150, 5500, 26600, 5652),
    ("pqc3", "L=24", 444, 20, 20, 14665, 15350, 2000, 25000, 6068),
    ("pqc3", "L=26", 480, 20, 20, 15875, 15050, 7200, 25200, 5164),
]

# Table res5 (5x5 world)
_RES5 = [
    ("nn", "(8;8)", 131, 1, 20, 49825, 50000, 46500, 50000, 762),
    ("nn", "(16;8)", 227, 4, 20, 49515, 50000, 42500, 50000, 1641),
    ("nn", "(16;16)", 387, 8, 20, 46570, 50000, 32400, 50000, 5104),
    ("nn", "(32;16)", 707, 15, 20, 42040, 41350, 29700, 50000, 6291),
    ("nn", "(32;32)", 1283, 17, 20, 40055, 40900, 23300, 50000, 8465),
    ("nn", "(64;32)", 2435, 18, 20, 32135, 30850, 22000, 50000, 7845),
    ("nn", "(64;64)", 4611, 20, 20, 29475, 28450, 23300, 40400, 4218),
    ("nn", "(128;64)", 8963, 20, 20, 25540, 24950, 19500, 31600, 3132),
    ("nn", "(128;128)", 17411, 20, 20, 22870, 22100, 15900, 35900, 4301),
    ("nn", "(256;128)", 34307, 20, 20, 22220, 21100, 17700, 33500, 4017),
    ("pqc1", "L=12", 156, 4, 20, 48005, 50000, 31400, 50000, 4644),
    ("pqc1", "L=15", 192, 12, 20, 46390, 47700, 36500, 50000, 4021),
    ("pqc1", "L=18", 228, 18, 20, 40410, 39850, 25900, 50000, 6182),
    ("pqc1", "L=21", 264, 20, 20, 37375, 34500, 29400, 49700, 6546),
    ("pqc1", "L=24", 300, 20, 20, 35190, 33600, 27400, 47200, 5216),
    ("pqc1", "L=27", 336, 19, 20, 35685, 32900, 19300, 50000, 7881),
    ("pqc1", "L=30", 372, 20, 20, 30995, 31400, 8500, 46600, 9123),
    ("pqc1", "L=33", 408, 20, 20, 28155, 27900, 19100, 38500, 5752),
    ("pqc1", "L=36", 444, 20, 20, 29260, 29300, 15800, 47000, 6614),
    ("pqc1", "L=39", 480, 20, 20, 25110, 26550, 12900, 33500, 5309),
    ("pqc3", "L=8", 156, 13, 20, 43925, 45700, 32100, 50000, 6303),
    ("pqc3", "L=10", 192, 18, 20, 41645, 42500, 28800, 50000, 6744),
    ("pqc3", "L=12", 228, 20, 20, 35675, 35000, 27100, 47600, 6372),
    ("pqc3", "L=14", 264, 20, 20, 33885, 33400, 22400, 45200, 5778),
    ("pqc3", "L=16", 300, 20, 20, 32625, 33700, 23000, 43300, 5588),
    ("pqc3", "L=18", 336, 20, 20, 30765, 30300, 22600, 42200, 5212),
    ("pqc3", "L=20", 372, 20, 20, 29895, 31250, 20500, 39300, 5037),
    ("pqc3", "L=22", 408, 20, 20, 24530, 24900, 12800, 38600, 5762),
    ("pqc3", "L=24", 444, 20, 20, 27575, 28650, 9400, 38800, 7334),
    ("pqc3", "L=26", 480, 20, 20, 23635, 21800, 9700, 41600, 7535),
]

#: Tables res3, res4, res5, keyed by world name.
RES_TABLES: dict[str, list[tuple]] = {"3x3": _RES3, "4x4": _RES4, "5x5": _RES5}

#: The eight configurations of Table scaling: (arch, size_label).
SCALING_CONFIGS: list[tuple[str, str]] = [
    ("nn", "(16;8)"),
    ("nn", "(16;16)"),
    ("nn", "(64;32)"),
    ("nn", "(256;128)"),
    ("pqc1", "L=36"),
    ("pqc1", "L=39"),
    ("pqc3", "L=24"),
    ("pqc3", "L=26"),
]

#: Table scaling as printed: (arch, size_label) -> {world: (mean, std)}. See the module docstring
#: for its std convention and the 25,757 typo; comparisons use :data:`RES_TABLES` instead.
SCALING_PRINTED: dict[tuple[str, str], dict[str, tuple[int, int]]] = {
    ("nn", "(16;8)"): {"3x3": (21075, 5050), "4x4": (35910, 7672), "5x5": (49515, 1684)},
    ("nn", "(16;16)"): {"3x3": (16405, 3129), "4x4": (24565, 13736), "5x5": (46570, 5237)},
    ("nn", "(64;32)"): {"3x3": (10635, 2290), "4x4": (15055, 4315), "5x5": (32135, 8049)},
    ("nn", "(256;128)"): {"3x3": (7495, 1359), "4x4": (11480, 3899), "5x5": (22220, 4122)},
    ("pqc1", "L=36"): {"3x3": (9150, 3746), "4x4": (17705, 4678), "5x5": (29260, 6614)},
    ("pqc1", "L=39"): {"3x3": (10060, 2905), "4x4": (16880, 7288), "5x5": (25110, 5309)},
    ("pqc3", "L=24"): {"3x3": (6850, 3146), "4x4": (14665, 6068), "5x5": (25757, 7334)},
    ("pqc3", "L=26"): {"3x3": (9515, 3347), "4x4": (15875, 5164), "5x5": (23635, 7535)},
}

#: The paper's budget of training iterations per static run (Sec. IV-B and Table hyper; an unsolved run counts
#: as this many steps in Tables res3-res5).
PAPER_BUDGET = 50_000
#: The paper's budget per world (Table hyper): 100,000 in the dynamic world.
PAPER_BUDGETS: dict[str, int] = {"3x3": PAPER_BUDGET, "4x4": PAPER_BUDGET, "5x5": PAPER_BUDGET, "dynamic": 100_000}

#: The pairs of Table scaling's configurations that the paper's reading of it compares (Sec. V,
#: "Static environments"), each ``(A, B)`` with A the one claimed (or tested) to need fewer steps:
#: every circuit against every NN (the same number of parameters: (16;8), (16;16); ten times:
#: (64;32); a hundred times: (256;128)), the larger NNs against the smaller, and the best PQC-3
#: against the best PQC-1 ("especially PQC-3").
CLAIM_PAIRS: list[tuple[tuple[str, str], tuple[str, str]]] = [
    *[(pqc, nn) for pqc in SCALING_CONFIGS[4:] for nn in SCALING_CONFIGS[:4]],
    (("nn", "(256;128)"), ("nn", "(64;32)")),
    (("nn", "(16;16)"), ("nn", "(16;8)")),
    (("pqc3", "L=24"), ("pqc1", "L=36")),
    (("pqc3", "L=24"), ("pqc1", "L=39")),
    (("pqc3", "L=26"), ("pqc1", "L=39")),
    (("pqc3", "L=26"), ("pqc1", "L=36")),
]

#: Table dyn_stats (dynamic world, 10 seeds): arch -> (size_label, params, steps to best,
#: reward mean, reward std, solved mean, solved std). Params from Sec. IV-B.
DYN_STATS: dict[str, tuple] = {
    "nn": ("(256;128)", 36611, 81500, 10.27, 1.37, 8.50, 0.92),
    "pqc1": ("L=24", 1191, 94200, 5.50, 3.12, 6.70, 1.79),
    "pqc3": ("L=16", 1191, 94500, 3.87, 3.53, 6.30, 1.27),
}

#: Wall-clock seconds per 1,000 training steps on the paper's workstation (Sec. IV-C, Table
#: wc_pqc; Threadripper 3975WX + RTX A6000, TensorFlow Quantum): (env, arch, size_label) ->
#: seconds. ``None`` as size_label means "any size of that arch"; the paper gives no other numbers.
WALLCLOCK_S_PER_1K: dict[tuple[str | None, str, str | None], float] = {
    (None, "nn", None): 25.0,
    ("5x5", "pqc1", "L=12"): 393.0,
    ("5x5", "pqc1", "L=39"): 1088.0,
    # the PQC-3 column: 361-994 s, nearly linear in L, from its smallest size to L=26
    ("5x5", "pqc3", "L=8"): 361.0,
    ("5x5", "pqc3", "L=26"): 994.0,
    ("dynamic", "pqc1", "L=24"): 3600.0,  # "about one hour per 1,000 steps"
    ("dynamic", "pqc3", "L=16"): 3600.0,
}


def res_table(env: str | None = None) -> pd.DataFrame:
    """Tables res3/res4/res5 as a DataFrame.

    Columns: env, arch, size_label, params, n_solved, n_runs, mean, median, min, max, std.
    ``env`` in {"3x3", "4x4", "5x5"} selects one table; None concatenates all three.
    """
    cols = ["arch", "size_label", "params", *STEP_COLUMNS]
    envs = [env] if env is not None else list(RES_TABLES)
    frames = []
    for e in envs:
        if e not in RES_TABLES:
            raise ValueError(f"expected env in {sorted(RES_TABLES)}; got {e!r}")
        df = pd.DataFrame(RES_TABLES[e], columns=cols)
        df.insert(0, "env", e)
        frames.append(df)
    return pd.concat(frames, ignore_index=True)


#: The protocol behind Table dyn_stats (Sec. IV-B): seeds per architecture and iterations per run.
DYN_SEEDS, DYN_ITERATIONS = 10, 100_000


def dyn_stats_table() -> pd.DataFrame:
    """Table dyn_stats: arch, size_label, params, best_step, reward_mean, reward_std,
    goals_mean, goals_std, n_runs (seeds) and final_step (iterations per run)."""
    rows = [(a, *v) for a, v in DYN_STATS.items()]
    df = pd.DataFrame(
        rows,
        columns=["arch", "size_label", "params", "best_step", "reward_mean", "reward_std",
                 "goals_mean", "goals_std"],
    )
    return df.assign(n_runs=DYN_SEEDS, final_step=DYN_ITERATIONS)


def wallclock_table() -> pd.DataFrame:
    """The paper's wall-clock numbers: env (None = any), arch, size_label (None = any), s_per_1k."""
    rows = [(e, a, s, v) for (e, a, s), v in WALLCLOCK_S_PER_1K.items()]
    return pd.DataFrame(rows, columns=["env", "arch", "size_label", "s_per_1k"])


def paper_wallclock(env: str, arch: str, size_label: str) -> float | None:
    """The paper's seconds per 1,000 steps for one configuration, or None if it gives none."""
    for key in ((env, arch, size_label), (None, arch, size_label), (env, arch, None), (None, arch, None)):
        if key in WALLCLOCK_S_PER_1K:
            return WALLCLOCK_S_PER_1K[key]
    return None
