"""The command line as a user runs it: wall time and peak memory of ``faceset fit PHOTO``
(default optimizer and ``--optimizer lm``) and ``faceset make PHOTO -o OUT`` (default spec),
a fresh process per call, for this checkout and a base source tree side by side.

Each call is a new ``python -m faceset.cli -q ...`` process with ``PYTHONPATH`` set to the
tree's ``src`` (start-up, imports, model load, detection, fit, texture and every output file
included). The trees alternate call by call (base, this, base, this, ...), so that the load of
a shared machine falls on both alike; the table gives the median and the range over the
rounds. CPU time (user + system, ``wait4``: the command's process and the processes it
started and waited for, ``make``'s fit helpers and render workers) is printed beside the wall
time: on a machine shared with other work it moves far less than the wall time does. Peak
memory is given twice: the largest maximum resident set of any one of those processes
(``wait4``), and the peak of their sum (the resident sets of the command's process and its
descendants, sampled every 50 ms from ``/proc``).

Before the timed rounds each tree runs every command once untimed (``--warm``, the default),
so that numba's kernels are compiled and the model's precomputations are cached on disk, as
they are for a user from the second photo on; each tree has its own ``$FACESET_CACHE``.
``--cold`` instead times the first call with an empty cache (numba's kernels still compiled).

    python bench/cli.py [--base DIR] [--rounds 3] [--photos dev,astronaut]
                        [--commands fit,fit-lm,make,make-w1] [--cold]

``--base``: a source tree to compare against (``git worktree add /tmp/speed-base COMMIT``);
without it only this checkout is measured. ``make-w1`` is ``make --workers 1`` (every fit
and render in the command's one process). ``--photos``: ``dev`` (a 2048 x 1364 press photo
of photos-dev), ``12mp`` (a 4352 x 2903 photo of photos-dev), ``noface`` (skimage's coffee
cup scaled to 4000 x 3000: 12 MP without a face; the command's one-line refusal is what is
timed), ``astronaut`` (skimage's 512 x 512 demo photo) or a path.
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

from common import REPO, shared_dir

COMMANDS = {
    "fit": lambda photo, out: ["fit", str(photo), "-o", str(out)],
    "fit-lm": lambda photo, out: ["fit", str(photo), "-o", str(out), "--optimizer", "lm"],
    "make": lambda photo, out: ["make", str(photo), "-o", str(out)],
    "make-w1": lambda photo, out: ["make", str(photo), "-o", str(out), "--workers", "1"],
}
PAGE = os.sysconf("SC_PAGE_SIZE")
DEV_PHOTOS = {"dev": "person03/img13.jpg", "12mp": "person13/img49.jpg"}


def photo_path(name: str, work: Path) -> Path:
    if name == "astronaut":
        import skimage.data
        from PIL import Image

        path = work / "astronaut.png"
        Image.fromarray(skimage.data.astronaut()).save(path)
        return path
    if name == "noface":
        import cv2
        import skimage.data

        path = work / "noface.jpg"
        big = cv2.resize(skimage.data.coffee(), (4000, 3000), interpolation=cv2.INTER_CUBIC)
        cv2.imwrite(str(path), cv2.cvtColor(big, cv2.COLOR_RGB2BGR))
        return path
    if name in DEV_PHOTOS:
        return shared_dir() / "data" / "photos-dev" / DEV_PHOTOS[name]
    return Path(name).resolve()


def _resident_mb(pid: int) -> float:
    try:
        pages = int(Path(f"/proc/{pid}/statm").read_text().split()[1])
    except (OSError, IndexError, ValueError):
        return 0.0
    return pages * PAGE / 2**20


def _descendants(pid: int) -> list[int]:
    """``pid`` and every process below it (from the parent ids in ``/proc/*/stat``)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                parent = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
            children.setdefault(parent, []).append(int(entry.name))
    found, todo = [], [pid]
    while todo:
        found.append(todo.pop())
        todo += children.get(found[-1], [])
    return found


class TreeMemory(threading.Thread):
    """The peak, while it runs, of the summed resident sets of a process and its descendants."""

    def __init__(self, pid: int):
        super().__init__(daemon=True)
        self.pid, self.peak, self.done = pid, 0.0, threading.Event()

    def run(self) -> None:
        while not self.done.wait(0.05):
            self.peak = max(self.peak, sum(_resident_mb(p) for p in _descendants(self.pid)))


def run_once(
    tree: Path, argv: list[str], cache: Path, refusal: bool = False
) -> tuple[float, float, float, float]:
    """(wall seconds, CPU seconds, peak resident MB of one process, peak MB of the process
    tree) of one ``faceset`` command from ``tree``'s sources; ``refusal``: the command must
    fail with one line on stderr (a photo without a face), anything else stops the bench."""
    env = dict(os.environ, PYTHONPATH=str(tree / "src"), FACESET_CACHE=str(cache))
    start = time.perf_counter()
    # the working directory is this checkout, so both trees find ../shared/models alike
    proc = subprocess.Popen(
        [sys.executable, "-m", "faceset.cli", "-q", *argv],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    memory = TreeMemory(proc.pid)
    memory.start()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - start
    memory.done.set()
    memory.join()
    stderr = proc.stderr.read().decode(errors="replace")
    proc.stderr.close()
    failed = os.waitstatus_to_exitcode(status) != 0
    if failed != refusal or (refusal and len(stderr.strip().splitlines()) != 1):
        sys.exit(f"{' '.join(argv)} {'failed' if failed else 'succeeded'} in {tree}:\n{stderr}")
    return wall, usage.ru_utime + usage.ru_stime, usage.ru_maxrss / 1024, memory.peak


def print_row(photo: str, command: str, samples: dict[str, list]) -> None:
    """One case: per tree the median wall time, its range, the median CPU time and the peak
    memory (one process's, the process tree's); with a base, the ratios this / base."""
    line = f"{photo:>10} {command:>8}"
    wall, cpu = {}, {}
    for name, runs in samples.items():
        walls = [w for w, _, _, _ in runs]
        wall[name] = statistics.median(walls)
        cpu[name] = statistics.median(c for _, c, _, _ in runs)
        peak = max(m for _, _, m, _ in runs)
        tree = max(t for _, _, _, t in runs)
        line += f" {wall[name]:>8.2f} {min(walls):>6.2f}-{max(walls):<6.2f}"
        line += f" {cpu[name]:>7.2f} {peak:>8.0f} {tree:>7.0f}"
    if "base" in samples:
        line += f" {wall['this'] / wall['base']:>9.2f} {cpu['this'] / cpu['base']:>5.2f}"
    print(line, flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--base", type=Path, help="a source tree to compare against")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--photos", default="dev,astronaut")
    parser.add_argument("--commands", default="fit,fit-lm,make")
    parser.add_argument(
        "--cold", action="store_true", help="time the first call (empty model cache)"
    )
    args = parser.parse_args()
    commands = [c for c in args.commands.split(",") if c]
    unknown = [c for c in commands if c not in COMMANDS]
    if unknown:
        sys.exit(f"unknown command {unknown[0]!r} (known: {', '.join(COMMANDS)})")
    work = Path(tempfile.mkdtemp(prefix="bench-cli-"))
    trees = {"this": REPO}
    if args.base is not None:
        if not (args.base / "src" / "faceset").is_dir():
            sys.exit(f"--base {args.base} is not a faceset source tree")
        trees = {"base": args.base.resolve(), "this": REPO}
    caches = {name: work / f"cache-{name}" for name in trees}
    photos = {name: photo_path(name, work) for name in args.photos.split(",") if name}
    cases = [(p, c) for p in photos for c in commands]
    if not args.cold:
        # numba's kernels and the model caches do not depend on the photo: the small demo
        # photo warms them; make at 32 px (its fit, texture and renderer) compiles what every
        # command runs
        print("warming up (numba kernels, model caches) ...", flush=True)
        small = photo_path("astronaut", work)
        for name, tree in trees.items():
            for command in ["make"] if any(c.startswith("make") for c in commands) else commands:
                out = work / f"warm-{name}-{command}"
                extra = ["--size", "32"] if command == "make" else []
                run_once(tree, COMMANDS[command](small, out) + extra, caches[name])
                shutil.rmtree(out)
    load = os.getloadavg()
    print(
        f"{args.rounds} rounds, {'cold' if args.cold else 'warm'} model cache, "
        f"{os.cpu_count()} CPUs, load average at the start {load[0]:.1f} {load[1]:.1f} "
        f"{load[2]:.1f}"
    )
    header = f"{'photo':>10} {'command':>8}"
    for name in trees:
        header += f" {name + ' s':>8} {'range':>13} {'cpu s':>7} {name + ' MB':>8} {'tree MB':>7}"
    print(header + (f" {'this/base':>9} {'cpu':>5}" if "base" in trees else ""), flush=True)
    samples = {(p, c, t): [] for p, c in cases for t in trees}
    for round_ in range(args.rounds):
        for photo, command in cases:
            for name, tree in trees.items():
                if args.cold:
                    shutil.rmtree(caches[name], ignore_errors=True)
                out = work / f"out-{name}"
                argv = COMMANDS[command](photos[photo], out)
                refusal = photo == "noface"
                samples[photo, command, name].append(run_once(tree, argv, caches[name], refusal))
                shutil.rmtree(out, ignore_errors=True)  # a refusal writes none
            if round_ == args.rounds - 1:
                print_row(photo, command, {t: samples[photo, command, t] for t in trees})
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")
    shutil.rmtree(work)


if __name__ == "__main__":
    main()
