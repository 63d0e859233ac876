"""The "Real time" section of a deployed run's page (issue 31): what metrics.json ``realtime``
measured (deploy/logs.py): deadline misses, loop jitter (how late each step started after
its deadline on the monotonic schedule), beacon latency, what an attacker process did
(deploy/attacker.py), and per link the beacons sent, received and lost with their latency
and information age."""

from __future__ import annotations

from html import escape

from .page import fmt_number, kv_table


def _ms(stats, key: str) -> str:
    value = stats.get(key) if isinstance(stats, dict) else None
    return "—" if not isinstance(value, (int, float)) or isinstance(value, bool) else f"{fmt_number(value)} ms"


def _fraction(value) -> str:
    return "—" if not isinstance(value, (int, float)) or isinstance(value, bool) else f"{100 * value:.3g} %"


def _count(value) -> str:
    return "—" if value is None else fmt_number(value) if isinstance(value, (int, float)) else str(value)


LINK_COLUMNS = ("link (receiver <- sender)", "sent", "received", "unique", "loss", "emulated drops",
                "latency p50", "latency p99", "age p50", "age p99")


def realtime_section(rt: dict) -> str:
    """The section's HTML (every value escaped) from metrics.json ``realtime``."""
    misses, steps = rt.get("deadline_misses"), rt.get("steps_logged")
    jitter, latency = rt.get("jitter") or {}, rt.get("beacon_latency") or {}
    summary = {
        "control period": rt.get("control_period_s"),
        "deadline misses": f"{_count(misses)} of {_count(steps)} steps ({_fraction(rt.get('deadline_miss_fraction'))})",
        "loop jitter p50 / p99 / max": f"{_ms(jitter, 'p50_ms')} / {_ms(jitter, 'p99_ms')} / {_ms(jitter, 'max_ms')}",
        "beacon latency p50 / p99 / max": f"{_ms(latency, 'p50_ms')} / {_ms(latency, 'p99_ms')} / "
                                          f"{_ms(latency, 'max_ms')}",
        "clock": rt.get("clock"),
    }
    if rt.get("faults"):
        summary["injected faults"] = ", ".join(str(f) for f in rt["faults"])
    if rt.get("interrupted"):
        summary["interrupted"] = "yes: stopped before the scenario's end"
    if "authenticated" in rt:
        summary["beacons signed (--auth)"] = "yes" if rt["authenticated"] else "no"
    attacker = rt.get("attacker")
    if isinstance(attacker, dict) and attacker.get("ran"):
        flooded = attacker.get("flooded") or {}
        summary["attacker (its own process)"] = (
            f"{', '.join(str(a) for a in attacker.get('attacks', []))}: {_count(attacker.get('forged'))} forged "
            f"beacons sent, {_count(attacker.get('forged_accepted'))} taken by their receivers, "
            f"{_count(attacker.get('rejected_datagrams'))} datagrams rejected"
            + (f", {_count(sum(flooded.values()))} flood datagrams" if flooded else ""))
    coordinator = rt.get("coordinator")
    if isinstance(coordinator, dict):  # a deployed junction's edge server (deploy/coordinator.py)
        orders = coordinator.get("orders") or []
        last = orders[-1]["members"] if orders and isinstance(orders[-1], dict) else []
        summary["coordinator (virtual-platoon order)"] = (
            f"{len(orders)} version(s), {_count(coordinator.get('orders_sent'))} sent; crossing order "
            + (" → ".join(f"vehicle {m[0]}" for m in last) if last else "none"))
    parts = [kv_table(summary, units={"control period": "s"})]
    links = rt.get("links") or {}
    if isinstance(links, dict) and links:
        head = "<tr>" + "".join(f"<th>{escape(c)}</th>" for c in LINK_COLUMNS) + "</tr>"
        rows = []
        for name, e in links.items():
            if not isinstance(e, dict):
                continue
            cells = [str(name), _count(e.get("sent")), _count(e.get("received")), _count(e.get("unique")),
                     _fraction(e.get("loss")), _count(e.get("emulated_drops")),
                     _ms(e.get("latency"), "p50_ms"), _ms(e.get("latency"), "p99_ms"),
                     _ms(e.get("age"), "p50_ms"), _ms(e.get("age"), "p99_ms")]
            rows.append("<tr>" + "".join(f"<td>{escape(c)}</td>" for c in cells) + "</tr>")
        parts.append('<table class="metrics">\n<thead>' + head + "</thead>\n<tbody>\n" + "\n".join(rows)
                     + "\n</tbody>\n</table>")
        parts.append('<p class="note">Latency: reception minus generation timestamp (clocks as stated above); '
                     "loss: the sender's beacons of the receiver's running time never received; age: the "
                     "information age the controller used at each step.</p>")
    return "\n".join(parts)
