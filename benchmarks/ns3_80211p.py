"""802.11p beacons: the frame level against ns-3 3.44 on the same case, and their speed.

    python benchmarks/ns3_80211p.py [--duration 20] [--spacing 9 40] [--vehicles 8 50] [--model-only]
    python benchmarks/ns3_80211p.py --speed [--repeat 5] [--runs 20]

The case (docs/network.md, "Validation"): n vehicles in a line ``spacing`` m apart
(front bumper to front bumper), each broadcasting a 200-byte beacon at 10 Hz from its
own random offset in the first period; 20 dBm, 5.89 GHz (channel 178), 6 Mbit/s in
10 MHz; Friis (free space) and Nakagami fading (m 1.5 below 80 m, 0.75 beyond); the
preamble detected from -94 dBm (ThresholdPreambleDetectionModel::MinimumRssi) and 4 dB
of SNR; NIST error model; noise figure 7 dB. ns-3: AdhocWifiMac (DCF, no QoS) with
WIFI_STANDARD_80211p over YansWifiChannel; the beacons go to the broadcast address
straight through the WifiNetDevice (LLC/SNAP + MAC header + FCS = 36 bytes on top).
platoonlab: ``network.radio.frame.line_experiment`` with the same parameters.

``--speed``: the cost of the analytical level in the platoon loop. cacc-sinusoid-80211p-50
(50 vehicles, 100 s, CACC, compiled engine) against the same scenario with today's
stochastic channel (uniform 0.4-1 ms latency, Bernoulli 5 % loss) instead of the radio,
``--runs`` runs each, median wall time of ``--repeat`` (after a warm-up run that compiles).

Per case: PDR per 50 m distance bin (over every ordered pair of the bin and every beacon
generated after the first second), latency p50/p99 (hand-off to the MAC to the end of
reception), and the wall time of each simulator in this process (ns-3's C++ event loop
without its import; the model's Python event loop). Results go to
benchmarks/results/ns3_80211p.json; tests/network/test_ns3.py compares the model with it.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

from platoonlab.network.radio.frame import line_experiment
from platoonlab.network.radio.params import Radio80211p

RESULTS = Path(__file__).parent / "results" / "ns3_80211p.json"
RADIO = Radio80211p(level="frame", error_model="nist")  # every other value: the defaults above
BIN = 50.0  # [m]
WARMUP = 1.0  # [s]
RATE = 10.0  # [Hz]

# The ns-3 side: a few C++ functions over ns-3's API (compiled by cppyy at run time), so
# that receptions are counted in C++ rather than through Python callbacks.
NS3_CASE = r"""
#include "ns3/core-module.h"
#include "ns3/mobility-module.h"
#include "ns3/network-module.h"
#include "ns3/wifi-module.h"
#include "ns3/propagation-module.h"
#include <vector>
#include <cstring>

namespace plab {
using namespace ns3;
static std::vector<long> sent, got;  // sent[j], got[i * n + j]
static std::vector<double> latency;
static int n_nodes = 0;
static double warmup = 1.0, stop_gen = 0.0;

static bool Receive(Ptr<NetDevice> dev, Ptr<const Packet> p, uint16_t, const Address&) {
    uint8_t buf[12];
    p->CopyData(buf, 12);
    int32_t sender; int64_t t_ns;
    std::memcpy(&sender, buf, 4); std::memcpy(&t_ns, buf + 4, 8);
    double t_gen = t_ns * 1e-9;
    if (t_gen >= warmup && t_gen <= stop_gen) {
        int i = dev->GetNode()->GetId();
        got[i * n_nodes + sender] += 1;
        latency.push_back(Simulator::Now().GetSeconds() - t_gen);
    }
    return true;
}

static void Send(Ptr<NetDevice> dev, int32_t sender, uint32_t bytes, double period) {
    uint8_t buf[2048] = {0};
    int64_t t_ns = Simulator::Now().GetNanoSeconds();
    std::memcpy(buf, &sender, 4); std::memcpy(buf + 4, &t_ns, 8);
    dev->Send(Create<Packet>(buf, bytes), dev->GetBroadcast(), 0x88DC);
    double t = Simulator::Now().GetSeconds();
    if (t >= warmup && t <= stop_gen) sent[sender] += 1;
    Simulator::Schedule(Seconds(period), &Send, dev, sender, bytes, period);
}

double Run(int n, double spacing, double duration, double rate, uint32_t bytes, double tx_dbm,
           double sens_dbm, uint32_t seed, double warm, const std::vector<double>& offsets) {
    RngSeedManager::SetSeed(seed);
    RngSeedManager::SetRun(1);
    n_nodes = n; warmup = warm; stop_gen = duration - 1.0 / rate;
    sent.assign(n, 0); got.assign(n * n, 0); latency.clear();
    NodeContainer nodes; nodes.Create(n);
    MobilityHelper mobility;
    Ptr<ListPositionAllocator> where = CreateObject<ListPositionAllocator>();
    for (int i = 0; i < n; ++i) where->Add(Vector(-spacing * i, 0.0, 0.0));
    mobility.SetPositionAllocator(where);
    mobility.SetMobilityModel("ns3::ConstantPositionMobilityModel");
    mobility.Install(nodes);
    YansWifiChannelHelper channel;
    channel.SetPropagationDelay("ns3::ConstantSpeedPropagationDelayModel");
    channel.AddPropagationLoss("ns3::FriisPropagationLossModel", "Frequency", DoubleValue(5.89e9));
    channel.AddPropagationLoss("ns3::NakagamiPropagationLossModel");
    YansWifiPhyHelper phy;
    phy.SetChannel(channel.Create());
    phy.Set("ChannelSettings", StringValue("{178, 10, BAND_5GHZ, 0}"));
    phy.Set("TxPowerStart", DoubleValue(tx_dbm));
    phy.Set("TxPowerEnd", DoubleValue(tx_dbm));
    phy.Set("TxGain", DoubleValue(0.0));
    phy.Set("RxGain", DoubleValue(0.0));
    phy.Set("RxNoiseFigure", DoubleValue(7.0));
    phy.SetErrorRateModel("ns3::NistErrorRateModel");
    phy.SetPreambleDetectionModel("ns3::ThresholdPreambleDetectionModel",
                                  "MinimumRssi", DoubleValue(sens_dbm), "Threshold", DoubleValue(4.0));
    WifiHelper wifi;
    wifi.SetStandard(WIFI_STANDARD_80211p);
    wifi.SetRemoteStationManager("ns3::ConstantRateWifiManager",
                                 "DataMode", StringValue("OfdmRate6MbpsBW10MHz"),
                                 "ControlMode", StringValue("OfdmRate6MbpsBW10MHz"),
                                 "NonUnicastMode", StringValue("OfdmRate6MbpsBW10MHz"));
    WifiMacHelper mac;
    mac.SetType("ns3::AdhocWifiMac", "QosSupported", BooleanValue(false));
    NetDeviceContainer devices = wifi.Install(phy, mac, nodes);
    wifi.AssignStreams(devices, seed);
    for (int i = 0; i < n; ++i) {
        devices.Get(i)->SetReceiveCallback(MakeCallback(&Receive));
        Simulator::Schedule(Seconds(offsets[i]), &Send, devices.Get(i), i, bytes, 1.0 / rate);
    }
    Simulator::Stop(Seconds(duration + 0.5));
    auto t0 = std::chrono::steady_clock::now();
    Simulator::Run();
    double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    Simulator::Destroy();
    return wall;
}
long Sent(int j) { return sent[j]; }
long Got(int i, int j) { return got[i * n_nodes + j]; }
int LatencyCount() { return (int)latency.size(); }
double Latency(int k) { return latency[k]; }
}
"""


def offsets(n: int, seed: int) -> np.ndarray:
    """Each vehicle's first beacon [s], uniform in the first period: the same in both simulators."""
    return np.random.default_rng(seed).random(n) / RATE


def ns3_case(n: int, spacing: float, duration: float, seed: int) -> dict:
    from ns import ns  # noqa: F401  (loads the libraries and headers)
    import cppyy

    if not hasattr(cppyy.gbl, "plab"):
        cppyy.cppdef("#include <chrono>\n" + NS3_CASE)
    plab = cppyy.gbl.plab
    first = cppyy.gbl.std.vector["double"](offsets(n, seed).tolist())
    wall = plab.Run(n, spacing, duration, RATE, RADIO.beacon_bytes, RADIO.tx_power_dbm, RADIO.sensitivity_dbm,
                    seed, WARMUP, first)
    sent = np.array([[plab.Sent(j) if i != j else 0 for j in range(n)] for i in range(n)])
    got = np.array([[plab.Got(i, j) for j in range(n)] for i in range(n)])
    latency = np.array([plab.Latency(k) for k in range(plab.LatencyCount())])
    x = -spacing * np.arange(n)
    return {"distance": np.abs(x[:, None] - x[None, :]), "sent": sent, "delivered": got, "latency": latency,
            "wall": wall}


def model_case(n: int, spacing: float, duration: float, seed: int) -> dict:
    t0 = time.perf_counter()
    out = line_experiment(RADIO, n, spacing, RATE, duration, seed, warmup=WARMUP, offsets=offsets(n, seed))
    out["wall"] = time.perf_counter() - t0
    return out


def summary(out: dict) -> dict:
    """PDR per 50 m bin (from the bin's lower edge) and latency quantiles."""
    d, sent, got = out["distance"], out["sent"], out["delivered"]
    pairs = sent > 0
    bins = {}
    for b in np.unique((d[pairs] // BIN).astype(int)):
        m = pairs & ((d // BIN).astype(int) == b)
        bins[str(int(b * BIN))] = {"pdr": float(got[m].sum() / sent[m].sum()), "beacons": int(sent[m].sum())}
    lat = out["latency"]
    return {"pdr_by_bin": bins, "latency_p50": float(np.quantile(lat, 0.5)),
            "latency_p99": float(np.quantile(lat, 0.99)), "receptions": int(lat.size), "wall": out["wall"]}


def speed(repeat: int, runs: int) -> dict:
    """Analytical 802.11p vs the stochastic channel: median simulation wall time [s]."""
    from platoonlab.core.rng import run_keys
    from platoonlab.scenario.build import build_model
    from platoonlab.scenario.load import load

    from platoonlab.scenario import schema as S
    from platoonlab.scenario.load import LoadedScenario

    radio = load("cacc-sinusoid-80211p-50", [f"runs={runs}"])
    net = radio.scenario.network.model_copy(update={
        "channel": None, "latency": S.UniformLatency(type="uniform", low=0.0004, high=0.001),
        "loss": S.BernoulliLoss(type="bernoulli", p=0.05)})
    stochastic = LoadedScenario(radio.scenario.model_copy(update={"network": net}), radio.source, radio.base_dir)
    from platoonlab.engine import compiled

    models = {label: build_model(loaded) for label, loaded in (("stochastic", stochastic), ("80211p-analytical", radio))}
    keys = run_keys(radio.scenario.seed, runs)
    for model in models.values():
        compiled.simulate(model, keys[:1], threads=1)  # compile
    walls = {label: [] for label in models}
    for _ in range(repeat):  # interleaved, one thread: drifts of a shared machine's load hit both alike
        for label, model in models.items():
            t0 = time.perf_counter()
            compiled.simulate(model, keys, threads=1)
            walls[label].append(time.perf_counter() - t0)
    out = {label: float(np.median(w)) for label, w in walls.items()}
    out["ratio"] = float(np.median(np.array(walls["80211p-analytical"]) / np.array(walls["stochastic"])))
    out.update({"runs": runs, "repeat": repeat, "vehicles": 50, "steps": 10001, "threads": 1,
                "load_average": list(__import__("os").getloadavg())})
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=20.0, help="simulated seconds per case")
    parser.add_argument("--spacing", type=float, nargs="+", default=[9.0, 40.0], help="[m]")
    parser.add_argument("--vehicles", type=int, nargs="+", default=[8, 50])
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--model-only", action="store_true", help="keep the stored ns-3 figures")
    parser.add_argument("--speed", action="store_true", help="analytical level vs the stochastic channel")
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--runs", type=int, default=20)
    args = parser.parse_args()
    stored = json.loads(RESULTS.read_text()) if RESULTS.is_file() else {"cases": {}}
    if args.speed:
        stored["speed"] = speed(args.repeat, args.runs)
        print(json.dumps(stored["speed"], indent=1))
        RESULTS.write_text(json.dumps(stored, indent=1) + "\n")
        return
    cases = stored["cases"]
    for spacing in args.spacing:
        for n in args.vehicles:
            key = f"n{n}-s{spacing:g}"
            case = cases.setdefault(key, {"vehicles": n, "spacing": spacing, "duration": args.duration})
            if not args.model_only:
                case["ns3"] = summary(ns3_case(n, spacing, args.duration, args.seed))
            case["model"] = summary(model_case(n, spacing, args.duration, args.seed))
            case["duration"] = args.duration
            print_case(key, case)
    stored.update({"radio": {k: v for k, v in vars(RADIO).items() if k != "background"},
                   "python": platform.python_version(), "machine": platform.machine()})
    RESULTS.parent.mkdir(exist_ok=True)
    RESULTS.write_text(json.dumps(stored, indent=1) + "\n")


def print_case(key: str, case: dict) -> None:
    ns3, model = case.get("ns3"), case["model"]
    print(f"\n{key}: {case['vehicles']} vehicles {case['spacing']:g} m apart, {case['duration']:g} s")
    print(f"{'bin [m]':>8} {'ns-3 PDR':>9} {'model PDR':>10} {'diff [pt]':>10}")
    for b, m in model["pdr_by_bin"].items():
        ref = None if ns3 is None else ns3["pdr_by_bin"].get(b, {}).get("pdr")
        diff = "" if ref is None else f"{100 * (m['pdr'] - ref):+10.2f}"
        print(f"{b:>8} {'' if ref is None else f'{ref:9.4f}':>9} {m['pdr']:10.4f} {diff}")
    for q in ("latency_p50", "latency_p99"):
        ref = None if ns3 is None else ns3[q]
        rel = "" if ref is None else f"{100 * (model[q] / ref - 1):+.1f} %"
        print(f"{q}: ns-3 {'' if ref is None else f'{1e6 * ref:.1f} us'}  model {1e6 * model[q]:.1f} us  {rel}")
    if ns3 is not None:
        print(f"wall: ns-3 {ns3['wall']:.2f} s  model {model['wall']:.2f} s  (ns-3 / model = "
              f"{ns3['wall'] / model['wall']:.2f})")


if __name__ == "__main__":
    main()
