"""Cost of recording a match, and of ``omni-replay info`` on a 10-minute match's file.

Run from the repository root: ``python bench/bench_recording.py [--duration 10] [--minutes 10]
[--domain-id 101] [--save game.mcap | --recording game.mcap] [--paired N]`` (``--recording``:
parts 2 and 3 only, part 2 from a recording made before).

1. A refereed 4v4 game (:func:`omni_bringup.match.play`, lockstep, both teams' whole stacks) of
   ``--duration`` sim seconds with the recorder (``omni-node recorder``, its own process, every
   topic but the eight omni-camera images) beside it. The recording's cost is the recorder
   process's CPU time (user + system, from ``wait4``) as a fraction of the match's wall time
   (the target is under 5 %: the share of one core it takes from the match), and as a share of
   the CPU time of every process of the match; and per recorded message, split into the
   recorder's start (before the match), its main thread and its other (DDS) threads during the
   match (``/proc/<pid>/task``), and what it takes after SIGINT (last round, closing the file).
   The taps' part, which runs in the match's own processes (:mod:`omni_runtime.tap`:
   serializing what they keep and sending the batches), is read from what the file says it
   cost (``mcap_io.COST_METADATA_NAME``, the taps' own count of their spinning threads' CPU
   time), and recorder and taps are given together.
2. A file the size of a 10-minute match: the game's recorded messages, topic by topic, repeated
   with shifted times to ``--minutes`` minutes of game at the recorded rates per sim second
   (the sim span is the recorded ``/clock``'s), written by
   :class:`omni_bringup.mcap_io.McapWriter` (zstd chunks, as the recorder writes). The figures
   are the CPU time per message of writing it (the writer's micro-bench), the wall time of
   ``omni-replay info`` on it (a new process, as a person runs it), of
   :func:`omni_bringup.mcap_io.read_info` in this process (target under 2 s), and of a scan of
   the same file cut in the middle (no summary: the case of a killed recorder).
3. With ``--paired N``: N pairs of games played at the same time, one recorded and one not
   (:func:`paired`): the cost of recording as the whole match sees it, the taps' serializing in
   the stack's processes (:mod:`omni_runtime.tap`) included, which part 1 does not count.

4. With ``--interleaved N`` (alone: parts 1 to 3 are not run): one recorded per-robot game whose
   recorder is paused and resumed through its services (``~/pause``, ``~/resume``) every
   ``--window`` sim seconds after ``--warmup``, in N blocks of four windows recorded / not / not /
   recorded (a drift of the host's speed within a block cancels). Each window's figures are taken
   after its first ``--settle`` sim seconds (the switch has reached the taps by then): wall
   seconds and CPU seconds of the match's processes per sim second (bench_match's sampler; the
   runner's own process is left out, it runs the probe below). The recording's cost is, per
   block, the recorded windows' wall (and CPU) per sim second over the others', minus one;
   printed per block, and as the mean with its 95 % confidence interval. The host's speed
   swings by tens of percent within seconds, so a thread of this process reads it four times a
   second (:func:`bench.machine.probe_ms`, about 2 % of a core, in both kinds of window), and
   the costs are given again with every window's figures divided by its mean probe time. It
   narrowed one run's interval (16 blocks in a slow spell: wall time +4.7 +-6.4 %, by the probe
   +2.7 +-4.5 %) and not another's (32 blocks, 773 s at 1.10x: +4.9 +-1.4 %, by the probe
   +5.8 +-1.6 %): much of a block's spread is the game's own phases. A paused recorder
   still runs (its discovery, its subscriptions to the few topics no tap serves, whose
   messages it drops), so this is the cost of the writing and of the taps, a little under that
   of the whole recorder. Paired games (part 3) differ by as much as the recording costs;
   windows of one game share the machine's hour.

Figures are printed; no assertion on any of them.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # run from a checkout

from bench.machine import DOMAIN_ID, reference_ms
from omni_bringup import mcap_io
from omni_bringup.procstat import thread_cpu_seconds
from omni_bringup.recorder import provenance, recorder_command

ROOT = Path(__file__).resolve().parents[1]
EXCLUDE = [".*/image$"]


def _cpu(ru: resource.struct_rusage) -> float:
    return ru.ru_utime + ru.ru_stime


def record_match(path: Path, duration: float, domain_id: int) -> dict[str, float]:
    """A ``duration`` s game with the recorder beside it; CPU and wall figures."""
    from omni_bringup.match import play

    env = dict(os.environ, ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    cmd = recorder_command(path, exclude=EXCLUDE, metadata_json=json.dumps(
        provenance(seed=1, bench="bench_recording")))
    before = _cpu(resource.getrusage(resource.RUSAGE_CHILDREN))
    with open(path.with_suffix(".log"), "wb") as log:
        rec = subprocess.Popen(cmd, env=env, cwd=ROOT, stdout=log, stderr=subprocess.STDOUT)
    up = during = (0.0, 0.0)
    try:
        time.sleep(3.0)  # up and looking for topics before the bridge's first tick
        up = thread_cpu_seconds(rec.pid)
        game = play("per-robot", 1, domain_id, duration, 20.0 * duration + 120.0, "baseline")
        during = thread_cpu_seconds(rec.pid)
    finally:
        rec.send_signal(signal.SIGINT)
        _pid, status, ru = os.wait4(rec.pid, 0)
        rec.returncode = os.waitstatus_to_exitcode(status)
    recorder_cpu = _cpu(ru)
    match_cpu = _cpu(resource.getrusage(resource.RUSAGE_CHILDREN)) - before - recorder_cpu
    match_cpu += _cpu(resource.getrusage(resource.RUSAGE_SELF))
    return {"sim_s": game["sim_seconds"], "wall_s": game["wall_seconds"],
            "recorder_cpu_s": recorder_cpu, "match_cpu_s": match_cpu,
            "recorder_exit": float(rec.returncode), "startup_cpu_s": sum(up),
            "main_cpu_s": during[0] - up[0], "threads_cpu_s": during[1] - up[1],
            "close_cpu_s": recorder_cpu - sum(during)}


def sim_span(src: Path) -> float:
    """Sim seconds a recording covers: its first to its last ``/clock``."""
    clock = [m.publish_time for m in mcap_io.read_messages(src, ["/clock"])]
    if len(clock) < 2:
        raise SystemExit(f"{src}: no /clock recorded: not a recorded game")
    return (clock[-1] - clock[0]) * 1e-9


def synthesize(src: Path, out: Path, minutes: float) -> tuple[int, float]:
    """``src`` repeated to ``minutes`` minutes of game at its rates per sim second, log times
    spread as in a real-time game, a chunk a second as the recorder closes them in a real-time
    game; (messages, CPU seconds to write them)."""
    info = mcap_io.read_info(src)
    sim_s = sim_span(src)
    span = max(info.end_ns - info.start_ns, 1)
    scale = sim_s * 1e9 / span  # wall ns of the loaded lockstep run -> game ns
    msgs = list(mcap_io.read_messages(src))
    t0 = time.process_time()  # CPU, not wall: a loaded machine does not inflate it
    writer = mcap_io.McapWriter(out, compression="zstd", flush_period=1e9,
                                library="bench_recording")
    writer.add_metadata(mcap_io.METADATA_NAME, info.metadata.get(mcap_io.METADATA_NAME, {}))
    channels = {t.topic: writer.channel(t.topic, t.type, mcap_io.qos_yaml(t.qos))
                for t in info.topics}
    total = round(minutes * 60e9)
    shift = 0
    written = 0
    next_chunk = 1_000_000_000
    while shift < total:
        for m in msgs:
            t = round((m.log_time - info.start_ns) * scale) + shift
            if t >= total:
                break
            if t >= next_chunk:  # the recorder closes a chunk every second (flush_period)
                writer.flush()
                next_chunk += 1_000_000_000
            writer.write(channels[m.topic], m.data, info.start_ns + t)
            written += 1
        shift += round(sim_s * 1e9)
    writer.close()
    return written, time.process_time() - t0


def record(rec: Path, args: argparse.Namespace) -> None:
    """Part 1: the game with the recorder; prints its figures."""
    print(f"== recording a {args.duration:.0f} s 4v4 game (domain {args.domain_id}) ...",
          flush=True)
    r = record_match(rec, args.duration, args.domain_id)
    info = mcap_io.read_info(rec)
    print(f"recorded {info.message_count} messages on {len(info.topics)} topics, "
          f"{info.size / 1e6:.1f} MB in {info.chunks} chunks, recorder exit "
          f"{r['recorder_exit']:.0f}, warnings: {info.warnings or 'none'}")
    print(f"match: {r['sim_s']:.1f} s sim in {r['wall_s']:.1f} s wall; CPU of the match's "
          f"processes {r['match_cpu_s']:.1f} s, of the recorder {r['recorder_cpu_s']:.2f} s")
    n = max(info.message_count, 1)
    print(f"recorder CPU: {r['startup_cpu_s']:.2f} s starting (before the match), "
          f"{r['main_cpu_s']:.2f} s main thread + {r['threads_cpu_s']:.2f} s other (DDS) threads "
          f"during it ({1e6 * r['main_cpu_s'] / n:.1f} + {1e6 * r['threads_cpu_s'] / n:.1f} us "
          f"per message), {r['close_cpu_s']:.2f} s after SIGINT; "
          f"{1e6 * r['recorder_cpu_s'] / n:.1f} us per message in all")
    print(f"recording cost: {100 * r['recorder_cpu_s'] / r['wall_s']:.2f} % of the match "
          f"wall time (target < 5 %), {100 * r['recorder_cpu_s'] / r['match_cpu_s']:.2f} % "
          "of the match's CPU time")
    cost = info.metadata.get(mcap_io.COST_METADATA_NAME, {})
    taps = float(cost.get("taps_cpu_s", "nan"))
    whole = r["recorder_cpu_s"] + taps
    print(f"the taps (the file's {mcap_io.COST_METADATA_NAME} metadata: their flushes in the "
          f"spinning threads of {cost.get('tap_sources', '?')} processes of the match): "
          f"{taps:.2f} CPU s, {1e6 * taps / n:.1f} us per message; recorder and taps together "
          f"{100 * whole / r['wall_s']:.2f} % of the match wall time, "
          f"{100 * whole / (r['match_cpu_s'] + r['recorder_cpu_s']):.2f} % of all CPU time")


def paired(args: argparse.Namespace) -> None:
    """Part 3 (``--paired N``): N pairs of the same game (``omni-match``, per-robot, seed 1)
    played at the same time on two domains, one recorded and one not, so that both share what
    the machine is doing; the recording's cost is the difference of their CPU per sim second
    (every process of each match, the recorder and the taps' serializing included)."""
    for k in range(args.paired):
        print(f"== pair {k + 1} of {args.paired}: a {args.duration:.0f} s game recorded and "
              "the same not, side by side ...", flush=True)
        with tempfile.TemporaryDirectory() as tmp:
            runs = {}
            for label, domain, extra in (
                    ("recorded", args.domain_id + 1, ["--record", str(Path(tmp) / "p.mcap")]),
                    ("not recorded", args.domain_id + 2, ["--no-record"])):
                runs[label] = subprocess.Popen(
                    [sys.executable, "-m", "omni_bringup.match", "--duration",
                     str(args.duration), "--domain-id", str(domain), "--report",
                     str(Path(tmp) / f"{domain}.png"), "--json", *extra],
                    cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
            games = {label: json.loads(proc.communicate()[0])
                     for label, proc in runs.items()}
        a, b = games["recorded"], games["not recorded"]
        ca, cb = a["cpu_seconds_per_sim_second"], b["cpu_seconds_per_sim_second"]
        print(f"recorded: {ca:.3f} CPU s per sim s, {a['sim_seconds'] / a['wall_seconds']:.2f}x; "
              f"not recorded: {cb:.3f}, {b['sim_seconds'] / b['wall_seconds']:.2f}x; "
              f"recording costs {100 * (ca - cb) / cb:+.1f} % of the match's CPU, "
              f"{100 * (a['wall_seconds'] / b['wall_seconds'] - 1):+.1f} % of its wall time "
              f"({100 * (b['real_time_factor'] / a['real_time_factor'] - 1):+.1f} % of the time "
              "played, start and end left out)")


class _Pauser:
    """Calls the recorder's ``~/pause`` and ``~/resume`` from a thread with an rclpy context of
    its own (the match runner's loop only asks, in :meth:`ask`: a call must not hold up its
    loop); keeps when each was asked and answered (monotonic s)."""

    def __init__(self, domain_id: int, recorder: str = "/recorder") -> None:
        import queue
        import threading

        from std_srvs.srv import Trigger

        from omni_bringup.match import observer_node

        self._request = Trigger.Request()
        self._context, self._node, self._executor = observer_node(domain_id, "bench_pauser",
                                                                    alone=False)
        self._clients = {paused: self._node.create_client(Trigger, f"{recorder}/{name}")
                         for paused, name in ((True, "pause"), (False, "resume"))}
        self._queue: queue.Queue[tuple[bool, float] | None] = queue.Queue()
        #: (paused, asked, answered or None, the service's success)
        self.calls: list[tuple[bool, float, float | None, bool]] = []
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def ask(self, paused: bool) -> None:
        self._queue.put((paused, time.monotonic()))

    def _run(self) -> None:
        while (item := self._queue.get()) is not None:
            paused, asked = item
            client = self._clients[paused]
            answer = None
            if client.wait_for_service(timeout_sec=10.0):
                future = client.call_async(self._request)
                self._executor.spin_until_future_complete(future, timeout_sec=10.0)
                answer = future.result() if future.done() else None
            self.calls.append((paused, asked, time.monotonic() if answer else None,
                               bool(answer and answer.success)))

    def close(self) -> None:
        self._queue.put(None)
        self._thread.join(timeout=30.0)
        self._executor.shutdown(timeout_sec=1.0)
        self._node.destroy_node()
        self._context.try_shutdown()


def interleaved(args: argparse.Namespace) -> None:
    """Part 4 (``--interleaved N``, module docstring)."""
    import threading

    from bench.bench_match import BENCH, OBSERVER, ProcessSampler, SimTimeProbe
    from bench.machine import probe_ms
    from omni_bringup.match import play
    from omni_bringup.match_stats import mean_interval

    window, settle, warmup = args.window, args.settle, args.warmup
    windows = 4 * args.interleaved
    duration = warmup + windows * window
    recorded = [k % 4 in (0, 3) for k in range(windows)]  # on, off, off, on per block
    print(f"== one {duration:.0f} s 4v4 game recorded, its recorder paused and resumed every "
          f"{window:g} sim s after {warmup:g} s ({args.interleaved} blocks of 4 windows) ...",
          flush=True)
    probes: list[tuple[float, float]] = []  # wall s, probe ms
    done = threading.Event()

    def probe() -> None:
        while not done.wait(0.25):
            probes.append((time.monotonic(), probe_ms()))

    prober = threading.Thread(target=probe, daemon=True)
    pauser = _Pauser(args.domain_id)
    with tempfile.TemporaryDirectory() as tmp, ProcessSampler(interval=0.5) as sampler:
        snapshot = SimTimeProbe(sampler)
        state = [True]

        def on_state(t: float) -> None:
            if not snapshot(t):
                return
            k = int((t - warmup) // window)
            if 0 <= k < windows and recorded[k] != state[0]:
                state[0] = recorded[k]
                pauser.ask(not recorded[k])

        speed = [reference_ms()]
        prober.start()
        try:
            game = play("per-robot", 1, args.domain_id, duration, 30.0 * duration + 120.0,
                        "baseline", record=str(Path(tmp) / "interleaved.mcap"),
                        on_state=on_state)
        finally:
            done.set()
            prober.join()
            pauser.close()
        speed.append(reference_ms())
        info = mcap_io.read_info(Path(tmp) / "interleaved.mcap")
    pauses = info.metadata.get(mcap_io.PAUSES_METADATA_NAME, {})
    lags = [answered - asked for _, asked, answered, _ in pauser.calls if answered is not None]
    failed = sum(1 for *_, ok in pauser.calls if not ok)
    print(f"played {game['sim_seconds']:.1f} s sim in {game['wall_seconds']:.1f} s wall "
          f"({game['real_time_factor']:.2f}x); {len(pauser.calls)} switches, {failed} failed, "
          f"answered in {max(lags, default=math.nan):.2f} s at most; the file: "
          f"{pauses.get('pauses', 0)} pauses, {pauses.get('paused_s', 0)} s paused, "
          f"{info.message_count} messages")

    # sim s, wall s, CPU s of the match's processes
    marks = [(t, wall, sum(v for k, v in cpu.items() if k not in (BENCH, OBSERVER)))
             for t, wall, cpu in snapshot.snapshots]

    def at(t: float) -> tuple[float, float, float]:
        return min(marks, key=lambda m: abs(m[0] - t))

    # wall s and CPU s per sim s, and the mean probe ms, window by window
    rates: list[tuple[float, float, float]] = []
    for k in range(windows):
        (t0, w0, c0), (t1, w1, c1) = at(warmup + k * window + settle), at(warmup + (k + 1) * window)
        span = max(t1 - t0, 1e-9)
        inside = [ms for w, ms in probes if w0 <= w <= w1] or [math.nan]
        rates.append(((w1 - w0) / span, (c1 - c0) / span, sum(inside) / len(inside)))
    # what is compared: the column of rates, and whether divided by the window's probe ms
    measures = {"wall time": (0, False), "CPU": (1, False), "wall time, by the probe": (0, True),
                "CPU, by the probe": (1, True)}
    costs: dict[str, list[float]] = {label: [] for label in measures}
    for b in range(args.interleaved):
        block = range(4 * b, 4 * b + 4)
        on = [rates[k] for k in block if recorded[k]]
        off = [rates[k] for k in block if not recorded[k]]
        for label, (col, by_probe) in measures.items():
            a = sum(r[col] / (r[2] if by_probe else 1.0) for r in on)
            c = sum(r[col] / (r[2] if by_probe else 1.0) for r in off)
            costs[label].append(100.0 * (a / c - 1.0))
        print(f"block {b + 1}: recorded {sum(r[0] for r in on) / 2:.3f} wall s and "
              f"{sum(r[1] for r in on) / 2:.3f} CPU s per sim s (probe "
              f"{sum(r[2] for r in on) / 2:.1f} ms), not {sum(r[0] for r in off) / 2:.3f} and "
              f"{sum(r[1] for r in off) / 2:.3f} ({sum(r[2] for r in off) / 2:.1f} ms): "
              + ", ".join(f"{label} {v[-1]:+.1f} %" for label, v in costs.items()))
    for label, values in costs.items():
        mean, low, high = mean_interval(values)
        print(f"recording costs {mean:+.1f} % of the match's {label} (95 % CI "
              f"+-{(high - low) / 2:.1f}, "
              f"{len(values)} blocks; target: under 5 % of the wall time)")
    print(f"machine speed (bench/machine.py): {speed[0]:.1f} ms before, {speed[1]:.1f} ms after")


def main() -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n")[0])
    parser.add_argument("--duration", type=float, default=10.0, help="game length, sim s")
    parser.add_argument("--minutes", type=float, default=10.0, help="synthesized length")
    parser.add_argument("--domain-id", type=int, default=DOMAIN_ID)
    parser.add_argument("--save", help="keep the game's recording in this file")
    parser.add_argument("--recording", help="a game recorded before: no new game")
    parser.add_argument("--paired", type=int, default=0, metavar="N",
                        help="then N side-by-side pairs, recorded and not (part 3)")
    parser.add_argument("--interleaved", type=int, default=0, metavar="N",
                        help="only part 4: one game, N blocks of recorded / paused windows")
    parser.add_argument("--window", type=float, default=6.0, help="part 4: sim s a window")
    parser.add_argument("--settle", type=float, default=1.0,
                        help="part 4: sim s of a window left out after its switch")
    parser.add_argument("--warmup", type=float, default=5.0, help="part 4: sim s before")
    args = parser.parse_args()
    if args.interleaved:
        interleaved(args)
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        rec = Path(args.recording) if args.recording else Path(tmp) / "match.mcap"
        if not args.recording:
            record(rec, args)
        if args.save:
            shutil.copyfile(rec, args.save)
        info = mcap_io.read_info(rec)
        per_s = info.message_count / max(sim_span(rec), 1e-9)
        print(f"rate: {per_s:.0f} messages per sim second, "
              f"{info.size / max(sim_span(rec), 1e-9) / 1e3:.0f} kB per sim second "
              "(images excluded)")
        big = Path(tmp) / "ten_minutes.mcap"
        print(f"== synthesizing {args.minutes:.0f} minutes from it ...", flush=True)
        n, write_s = synthesize(rec, big, args.minutes)
        size = big.stat().st_size
        print(f"wrote {n} messages, {size / 1e6:.1f} MB, in {write_s:.1f} s CPU "
              f"({1e6 * write_s / max(n, 1):.2f} us per message: McapWriter.write and the loop)")
        t0 = time.perf_counter()
        proc = subprocess.run([sys.executable, "-m", "omni_bringup.replay", "info", str(big)],
                              cwd=ROOT, capture_output=True, text=True)
        cli_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        big_info = mcap_io.read_info(big)
        read_s = time.perf_counter() - t0
        print(f"omni-replay info: {cli_s:.2f} s (exit {proc.returncode}, new process, target "
              f"< 2 s); read_info in process {read_s * 1e3:.1f} ms "
              f"({big_info.message_count} messages, {big_info.chunks} chunks)")
        cut = Path(tmp) / "cut.mcap"
        with open(big, "rb") as f, open(cut, "wb") as g:
            g.write(f.read(size // 2))
        t0 = time.perf_counter()
        cut_info = mcap_io.read_info(cut)
        scan_s = time.perf_counter() - t0
        print(f"read_info on the file cut in half (a scan): {scan_s:.2f} s, "
              f"{cut_info.message_count} messages read back")
    paired(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
