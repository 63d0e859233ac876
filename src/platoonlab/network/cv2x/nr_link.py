"""NR-V2X Mode 2's link level: which MCS carries a packet in one sub-channel, and that MCS's BLER(SINR)
curve for NR's LDPC code (docs/network.md, "NR link level").

The PSSCH's resource elements in one sub-channel of n_PRB PRBs, TS 38.214 8.1.3.2:

    N'_RE = 12 (N_sh - N_PSFCH) - N_oh - N_DMRS,   N_RE = N'_RE n_PRB - N_SCI1 - N_SCI2            (L-1)

N_sh = 14 - 2 symbols (the first, AGC, and the last, guard, are not counted), no PSFCH, N_oh = 0
(sl-X-Overhead), N_DMRS = 12 REs a PRB for 2 DM-RS symbols (Table 8.1.3.2-1), the PSCCH over 10 PRBs and
3 symbols: N_SCI1 = 12 x 10 x 3 = 360, and the second-stage SCI (format 2-A, 35 bits + 24 CRC, QPSK)
TS 38.212 8.4.4's Q' = ceil(59 beta / (2 R)) + gamma (gamma: the REs that complete its last PRB,
beta_offset = 1.125). The transport block of MCS (Q_m, R) of Table 5.1.3.1-1 (sidelink's default MCS
table, TS 38.214 8.1.3.1), for N_info = N_RE R Q_m <= 3824, TS 38.214 5.1.3.2:

    n = max(3, floor(log2 N_info) - 6),  N'_info = max(24, 2^n floor(N_info / 2^n)),
    TBS = the smallest entry of Table 5.1.3.2-1 not below N'_info                                  (L-2)

The packet goes in the lowest MCS whose TBS holds it. Its LDPC code (TS 38.212 7.2.2, 5.2.2): base graph 2
when TBS <= 292, R <= 0.25, or TBS <= 3824 and R <= 0.67; one code block (B = TBS + 16 CRC bits <= 3840)
of K = 10 Z_c bits, Z_c the smallest lifting size (Table 5.3.2-1) with 10 Z_c >= B.                (L-3)

Its BLER(SINR) is the AWGN link-level curve of that MCS and base graph for the largest simulated code
block not above K (5G-LENA's lookup), from the tables of 5G-LENA's NR error model (CTTC, ns-3 ``nr``
module, model/nr-eesm-t1.cc, ``BlerForSinr1``, MCS Table 1; Lagen, Wanuga, Elkotby, Goyal, Patriciello,
Giupponi, "New Radio Physical Layer Abstraction for System-Level Simulations of 5G Networks", IEEE ICC
2020), stored in data/nr-bler-5g-lena-t1-bg2.csv, linear in BLER between its SINR points, 1 below the
first, its last value (0 or 1e-4) beyond the last. 5G-LENA applies them to the effective SINR (EESM) of a fading
channel's resource blocks; here the SINR is the wideband one of the path loss and shadowing alone (no
fast fading; LTE's curves have the fading of 280 km/h in them: docs/network.md).
"""

from __future__ import annotations

import csv
import math
from functools import lru_cache
from importlib import resources

import numpy as np

# TS 38.214 Table 5.1.3.1-1: (Q_m, R x 1024) of MCS 0..28.
MCS_TABLE_1 = ((2, 120), (2, 157), (2, 193), (2, 251), (2, 308), (2, 379), (2, 449), (2, 526), (2, 602), (2, 679),
               (4, 340), (4, 378), (4, 434), (4, 490), (4, 553), (4, 616), (4, 658),
               (6, 438), (6, 466), (6, 517), (6, 567), (6, 616), (6, 666), (6, 719), (6, 772), (6, 822), (6, 873),
               (6, 910), (6, 948))
# TS 38.214 Table 5.1.3.2-1: TBS for N_info <= 3824.
TBS_TABLE = (24, 32, 40, 48, 56, 64, 72, 80, 88, 96, 104, 112, 120, 128, 136, 144, 152, 160, 168, 176, 184, 192,
             208, 224, 240, 256, 272, 288, 304, 320, 336, 352, 368, 384, 408, 432, 456, 480, 504, 528, 552, 576,
             608, 640, 672, 704, 736, 768, 808, 848, 888, 928, 984, 1032, 1064, 1128, 1160, 1192, 1224, 1256,
             1288, 1320, 1352, 1416, 1480, 1544, 1608, 1672, 1736, 1800, 1864, 1928, 2024, 2088, 2152, 2216,
             2280, 2408, 2472, 2536, 2600, 2664, 2728, 2792, 2856, 2976, 3104, 3240, 3368, 3496, 3624, 3752, 3824)
# TS 38.212 Table 5.3.2-1: the LDPC lifting sizes Z (all sets), up to 384.
LIFTING = sorted({a * 2 ** j for a, top in ((2, 7), (3, 7), (5, 6), (7, 5), (9, 5), (11, 5), (13, 4), (15, 4))
                  for j in range(top + 1) if a * 2 ** j <= 384})

SYMBOLS_SH = 12  # 14 - AGC - guard
DMRS_RE_PER_PRB = 12  # 2 DM-RS symbols, TS 38.214 Table 8.1.3.2-1
PSCCH_PRBS, PSCCH_SYMBOLS = 10, 3
SCI2_BITS = 35 + 24  # SCI format 2-A and its CRC (TS 38.212 8.3, 8.4.1)
SCI2_BETA = 1.125
DATA_FILE = "data/nr-bler-5g-lena-t1-bg2.csv"


def pssch_res(prbs: int, mcs: int) -> int:
    """(L-1) N_RE of the PSSCH in ``prbs`` PRBs at MCS ``mcs``."""
    q_m, r1024 = MCS_TABLE_1[mcs]
    q_sci2 = math.ceil(SCI2_BITS * SCI2_BETA / (2 * r1024 / 1024.0))
    q_sci2 += (-q_sci2) % 12  # gamma
    return (12 * SYMBOLS_SH - DMRS_RE_PER_PRB) * prbs - 12 * PSCCH_PRBS * PSCCH_SYMBOLS - q_sci2


def tbs(prbs: int, mcs: int) -> int:
    """(L-2) [bits]."""
    q_m, r1024 = MCS_TABLE_1[mcs]
    n_info = pssch_res(prbs, mcs) * r1024 / 1024.0 * q_m
    if n_info > 3824:
        raise ValueError(f"N_info = {n_info:.0f} > 3824: not a small transport block")
    n = max(3, math.floor(math.log2(n_info)) - 6)
    n_info = max(24, 2 ** n * math.floor(n_info / 2 ** n))
    return next(t for t in TBS_TABLE if t >= n_info)


def mcs_for(payload_bits: int, prbs: int) -> int:
    """The lowest MCS of Table 5.1.3.1-1 whose transport block in ``prbs`` PRBs holds the payload."""
    for mcs in range(len(MCS_TABLE_1)):
        try:
            if tbs(prbs, mcs) >= payload_bits:
                return mcs
        except ValueError:
            break
    raise ValueError(f"{payload_bits} bits do not fit one sub-channel of {prbs} PRBs")


def code_block(tbs_bits: int, mcs: int) -> tuple[int, int]:
    """(L-3) (base graph, K bits of the one code block)."""
    r = MCS_TABLE_1[mcs][1] / 1024.0
    graph = 2 if tbs_bits <= 292 or r <= 0.25 or (tbs_bits <= 3824 and r <= 0.67) else 1
    if graph != 2 or tbs_bits + 16 > 3840:
        raise ValueError("only one base-graph-2 code block is tabulated")
    b = tbs_bits + 16
    return graph, 10 * next(z for z in LIFTING if 10 * z >= b)


@lru_cache(maxsize=None)
def tables() -> dict:
    """{(mcs, simulated code block size): (SINR [dB], BLER)} of the data file."""
    rows: dict = {}
    text = resources.files("platoonlab.network.cv2x").joinpath(DATA_FILE).read_text()
    for row in csv.DictReader(line for line in text.splitlines() if not line.startswith("#")):
        rows.setdefault((int(row["mcs"]), int(row["cbs"])), []).append((float(row["sinr_db"]), float(row["bler"])))
    return {k: (np.array([p[0] for p in v]), np.array([p[1] for p in v])) for k, v in rows.items()}


@lru_cache(maxsize=None)
def link(payload_bytes: int, prbs: int) -> dict:
    """The MCS, TBS, code block and BLER curve (x [dB], y) of a packet in one sub-channel."""
    mcs = mcs_for(8 * payload_bytes, prbs)
    size = tbs(prbs, mcs)
    graph, k = code_block(size, mcs)
    simulated = [c for m, c in tables() if m == mcs and c <= k]
    if not simulated:
        raise ValueError(f"no simulated curve for MCS {mcs} at K <= {k}")
    x, y = tables()[(mcs, max(simulated))]
    return {"mcs": mcs, "tbs": size, "graph": graph, "k": k, "cbs": max(simulated), "x": x, "y": y,
            "n_re": pssch_res(prbs, mcs)}
