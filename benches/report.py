#!/usr/bin/env python3
"""Writes the measured section of benches/README.md from one run of benches/run.sh.

Our cases are the JSON lines the bench binaries append to DEFORMNET_BENCH_JSON; the peers are
refbench.py's results_<cmd>_t<threads>.json written in the same run. Each table row is one of
our cases with its median and spread (min-max over the samples), backend, peak resident memory
and, where a PyTorch/SciPy computation of the same thing was measured, that peer and the ratio
ours / peer (below 1: we are faster). Python 3 standard library only.
"""
import argparse
import glob
import json
import os
import platform
import re
import time

BEGIN = "<!-- benches/run.sh: begin (generated, do not edit by hand) -->"
END = "<!-- benches/run.sh: end -->"

SECTIONS = [
    ("FFD", r"^ffd "),
    ("Chamfer", r"^chamfer "),
    ("EMD", r"^emd"),
    ("Reference network (full width, 3.68M parameters)", r"^reference net"),
    ("DeformNet (no PyTorch peer exists)", r"^deformnet "),
]


def load_ours(path):
    cases = {}
    with open(path) as f:
        for line in f:
            line = line.strip()
            if line:
                r = json.loads(line)
                cases[r["case"]] = r  # a case measured twice: the later run
    return cases


def load_peers(folder):
    peers = {}
    for fn in sorted(glob.glob(os.path.join(folder, "results_*_t*.json"))):
        with open(fn) as f:
            r = json.load(f)
        peers[r["cmd"]] = r
    return peers


def case_of(result, **match):
    for c in result.get("cases", []):
        if all(c.get(k) == v for k, v in match.items()):
            return c
    return None


def peers_for(name, peers, threads):
    """[(label, stats)] of the peer computations measured for our case `name`."""
    out = []
    net, ffd, chamfer, emd = (peers.get(k) for k in ("net", "ffd", "chamfer", "emd"))
    if net and name.startswith("reference net"):
        key = {"B16 training step": "train_step_b16", "B16 forward": "forward_nograd_b16", "B1 inference": "inference_b1"}
        for k, v in key.items():
            if k in name and v in net:
                out.append((f"PyTorch {net['env']['torch']}", net[v]))
    m = re.match(r"^ffd (B16x1024|1x16384|1x1000000) fwd\+bwd, basis (precomputed|every call)", name)
    if ffd and m:
        tag = {"B16x1024": "b16_n1024", "1x16384": "b1_n16384", "1x1000000": "b1_n1000000"}[m.group(1)]
        c = case_of(ffd, tag=tag)
        variant = "precomp" if m.group(2) == "precomputed" else "full"
        if c:
            out.append((f"PyTorch {ffd['env']['torch']} ({variant})", c[variant]["fwd_bwd"]))
    m = re.match(r"^chamfer (fwd\+bwd|fwd) B(\d+) (\d+)x", name)
    if chamfer and m:
        c = case_of(chamfer, B=int(m.group(2)), N=int(m.group(3)))
        if c:
            which = "fwd_bwd" if m.group(1) == "fwd+bwd" else "fwd"
            kd = c.get(f"kdtree_workers{threads}") or c.get("kdtree_workers1")
            if kd:
                out.append((f"SciPy {chamfer['env']['scipy']} cKDTree, fwd only", kd["fwd"]))
            mm = c["torch"].get("mm", {})
            if which in mm:
                out.append((f"PyTorch {chamfer['env']['torch']} mm, {m.group(1)}", mm[which]))
    m = re.match(r"^emd exact dissimilar (\S+) (\d+)", name)
    pairs = peers.get("emdpairs")
    if pairs and m:
        c = case_of(pairs, pair=m.group(1), N=int(m.group(2)))
        if c:
            out.append((f"SciPy {pairs['env']['scipy']} cdist + linear_sum_assignment", c["total"]))
    m = re.match(r"^emd exact (\d+)", name)
    if emd and m:
        c = case_of(emd, N=int(m.group(1)))
        if c:
            out.append((f"SciPy {emd['env']['scipy']} cdist + linear_sum_assignment", c["total"]))
    return out


def backend_of(name):
    m = re.search(r"\[(\w+)\]$", name) or re.search(r"[ ,](ndarray|flex|wgpu)$", name)
    return m.group(1) if m else "cpu"


def fmt(ms):
    return f"{ms:.3g}" if ms < 100 else f"{ms:.0f}"


def spread(s):
    return f"{fmt(s['median_ms'])} ({fmt(s['min_ms'])}-{fmt(s['max_ms'])})"


def machine():
    cpu = ""
    try:
        with open("/proc/cpuinfo") as f:
            cpu = next((l.split(":", 1)[1].strip() for l in f if l.startswith("model name")), "")
    except OSError:
        pass
    return f"{cpu or platform.processor()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}"


def render(ours, peers, profile, measured):
    threads = next(iter(ours.values()))["threads"] if ours else 0
    lines = [
        BEGIN,
        "",
        f"### Measured by `benches/run.sh`, {measured}",
        "",
        f"- machine: {machine()}; threads: {threads} (ours and the peers'); profile: `{profile}`",
    ]
    if peers:
        env = next((p["env"] for p in peers.values() if p["env"].get("torch")), next(iter(peers.values()))["env"])
        busy = {k: round(v["cpu_busy_before"], 2) for k, v in peers.items() if "cpu_busy_before" in v}
        lines.append(
            f"- peers: PyTorch {env['torch']}, SciPy {env['scipy']}, NumPy {env['numpy']} "
            f"(`benches/refbench/refbench.py`, same run); CPU busy before each: {busy}"
        )
    else:
        lines.append("- peers: not measured in this run (no `--python`): ratios left empty")
    lines += [
        "- times in ms: median (min-max) over the samples; peak MiB: the case's peak resident memory "
        "(network cases, each run in a process of its own; the op cases share one process, so none is given)",
        "",
    ]
    for title, pattern in SECTIONS:
        rows = [(n, r) for n, r in ours.items() if re.search(pattern, n)]
        if not rows:
            continue
        lines += [f"#### {title}", "", "| case | backend | ours | peak MiB | peer | peer time | ours / peer |", "|---|---|---|---|---|---|---|"]
        for name, r in rows:
            # A peak is the case's own only if it ran alone (the net bench); the ops bench shares a process.
            mem = f"{r['peak_rss_mib']:.0f}" if r.get("peak_rss_mib") and r.get("own_process") else ""
            found = peers_for(name, peers, threads) or [("", None)]
            for label, p in found:
                ratio = f"**{r['median_ms'] / p['median_ms']:.3g}x**" if p else ""
                flag = " (other load)" if p and p.get("foreign_cores", 0) > 0.25 else ""
                peer_time = spread(p) + flag if p else ""
                case = re.sub(r"\s*\[\w+\]$", "", name)
                lines.append(f"| {case} | {backend_of(name)} | {spread(r)} | {mem} | {label} | {peer_time} | {ratio} |")
        lines.append("")
    lines.append(END)
    return "\n".join(lines)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--ours", required=True, help="JSON lines written by the bench binaries")
    ap.add_argument("--peers", help="refbench.py's --data folder of this run")
    ap.add_argument("--readme", required=True)
    ap.add_argument("--profile", default="bench")
    a = ap.parse_args()
    ours = load_ours(a.ours)
    peers = load_peers(a.peers) if a.peers and os.path.isdir(a.peers) else {}
    measured = time.strftime("%Y-%m-%d %H:%M", time.localtime(os.path.getmtime(a.ours)))
    section = render(ours, peers, a.profile, measured)
    text = open(a.readme).read() if os.path.exists(a.readme) else "# Benchmarks\n"
    if BEGIN in text and END in text:
        head, rest = text.split(BEGIN, 1)
        text = head + section + rest.split(END, 1)[1]
    else:
        text = text.rstrip("\n") + "\n\n## Latest run\n\n" + section + "\n"
    tmp = a.readme + ".tmp"
    with open(tmp, "w") as f:
        f.write(text)
    os.replace(tmp, a.readme)
    print(section)


if __name__ == "__main__":
    main()
