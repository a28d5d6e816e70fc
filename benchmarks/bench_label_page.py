"""A scripted labelling session in a real browser: seconds per answer and the picture's load time per state.

    python benchmarks/bench_label_page.py --log runs/quick-no_oracle-s0 [--every 10] [--screenshot docs/label-page.png]

Copies the log to a temporary folder (labelling writes into the run), starts ``sparq-replay label`` on a free
port of 127.0.0.1, and drives Debian's Chromium (headless, through chromium-driver) as a scripted person who
clicks the cube's centre in every picture: per answer, the wall time from one question to the next (click, store,
next question, next picture) and the picture's load time as the page measured it (from setting its source to its
load event). Then ``relabel`` writes the answers into a log, which ``load_replay_log`` reads as any log. Prints
the medians and the 90th percentiles; the numbers are of this machine, with whatever else it runs.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from selenium import webdriver
from selenium.webdriver.chrome.service import Service
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.common.by import By
from selenium.webdriver.support.ui import WebDriverWait

from sparq_replay.label.answers import read_answers
from sparq_replay.label.picture import Picture
from sparq_replay.label.relabel import relabel
from sparq_replay.replay.stream import load_replay_log


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--log", type=Path, required=True)
    ap.add_argument("--every", type=int, default=10)
    ap.add_argument("--screenshot", type=Path, default=None)
    ap.add_argument("--keep", type=Path, default=None, help="keep the labelled and the relabelled log under here")
    args = ap.parse_args()
    work = Path(args.keep) if args.keep else Path(tempfile.mkdtemp(prefix="bench-label-"))
    log_dir = work / "runs" / args.log.name
    shutil.copytree(args.log, log_dir)
    shutil.rmtree(log_dir / "human", ignore_errors=True)
    log = load_replay_log(log_dir)
    exe = Path(sys.executable).with_name("sparq-replay")
    server = subprocess.Popen([str(exe), "label", "--log", str(log_dir), "--port", "0", "--every", str(args.every),
                               "--who", "scripted"], stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True)
    url = re.search(r"http://\S+", server.stdout.readline())[0]
    opts = webdriver.ChromeOptions()
    opts.binary_location = shutil.which("chromium")
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
                "--window-size=800,1000", f"--user-data-dir={work / 'profile'}"):
        opts.add_argument(arg)
    driver = webdriver.Chrome(service=Service(shutil.which("chromedriver")), options=opts)
    p = Picture()
    per_answer, loads = [], []
    try:
        driver.get(url)
        wait = WebDriverWait(driver, 60, poll_frequency=0.01)
        body, pic = driver.find_element(By.TAG_NAME, "body"), driver.find_element(By.ID, "pic")
        steps = list(range(0, log.steps, args.every))
        for k, step in enumerate(steps):  # a cube pushed past the workspace's edge: clicked 3 px inside it
            wait.until(lambda d, s=step: body.get_attribute("data-step") == str(s)
                       and pic.get_attribute("data-ready") == "1")
            if k == 1 and args.screenshot:
                args.screenshot.parent.mkdir(parents=True, exist_ok=True)
                driver.save_screenshot(str(args.screenshot))
            loads.append(float(pic.get_attribute("data-load-ms")))
            t0 = time.perf_counter()
            col, row = (min(max(v, 3.0), p.size - 3.0) for v in p.to_pixel(*log.cube_pose[step, :2]))
            ActionChains(driver).move_to_element_with_offset(pic, round(col - p.size / 2),
                                                             round(row - p.size / 2)).click().perform()
            following = steps[k + 1] if k + 1 < len(steps) else "done"
            try:
                WebDriverWait(driver, 60, poll_frequency=0.01).until(
                    lambda d, s=following: body.get_attribute("data-step") == str(s)
                    and (s == "done" or pic.get_attribute("data-ready") == "1"))
            except Exception:
                status = driver.find_element(By.ID, "status").text
                raise SystemExit(f"answer {k} (step {step}, click {col:.1f}, {row:.1f}) not taken: {status!r}, "
                                 f"page at step {body.get_attribute('data-step')}") from None
            per_answer.append(time.perf_counter() - t0)
    finally:
        driver.quit()
        server.terminate()
        server.wait(timeout=30)
    answers = read_answers(log_dir)
    off = [np.hypot(a.x_m - log.cube_pose[s, 0], a.y_m - log.cube_pose[s, 1]) for s, a in answers.items()]
    t0 = time.perf_counter()
    m = relabel(log_dir, work / "runs" / f"{log_dir.name}-human")
    relabel_s = time.perf_counter() - t0
    back = load_replay_log(work / "runs" / f"{log_dir.name}-human")
    q = lambda xs, k: float(np.percentile(xs, k))  # noqa: E731
    print(f"log {log.run.manifest.run_id}: {log.steps} steps, every {args.every}th asked: {len(per_answer)} answers "
          f"in a real Chromium (headless)")
    print(f"seconds per answer (click to next picture shown): median {q(per_answer, 50):.3f}, 90th percentile "
          f"{q(per_answer, 90):.3f}")
    print(f"picture load time per state (ms, the page's own measure): median {q(loads, 50):.1f}, 90th percentile "
          f"{q(loads, 90):.1f}")
    print(f"stored answer - cube centre: median {1000 * np.median(off):.2f} mm, max {1000 * max(off):.2f} mm")
    print(f"relabel: {m.source['answered']} answers into {back.steps} steps in {relabel_s:.1f} s; teacher branch "
          f"success at answered steps {float(back.oracle.success[sorted(answers)].mean()):.3f}")
    if args.keep:
        print(f"kept: {work / 'runs'}")
    else:
        shutil.rmtree(work, ignore_errors=True)


if __name__ == "__main__":
    main()
