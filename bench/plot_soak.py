#!/usr/bin/python3
"""plot_soak.py SOAK.csv OUT.svg PID KILL_S TERM_S: the soak's figures against issue 19's targets
(RSS growth after the first 5 minutes < 5%, per-minute highest against per-minute highest; threads and fds flat, no lost answer, p99 within 2x
of the first 5 minutes) for the replica that served throughout (PID), and an SVG of RSS,
threads, fds and p99 per second with the chaos events marked. Standard library only."""
import csv
import sys

WARMUP_S = 300


def percentile(values, q):
    if not values:
        return 0.0
    values = sorted(values)
    return values[min(len(values) - 1, int(q * len(values)))]


def panel(series, title, unit, y0, height, width, marks):
    """One time series as an SVG polyline in a box of `height` px starting at y0."""
    xs = [s for s, _ in series]
    ys = [v for _, v in series]
    lo, hi = min(ys + [0]), max(ys + [1e-9])
    span = (hi - lo) or 1.0
    left, right = 60, width - 10
    t_max = max(xs) or 1

    def x(t):
        return left + (right - left) * t / t_max

    def y(v):
        return y0 + height - 20 - (height - 40) * (v - lo) / span

    points = " ".join(f"{x(t):.1f},{y(v):.1f}" for t, v in series)
    parts = [
        f'<text x="{left}" y="{y0 + 14}" font-size="13">{title} ({unit}); max {hi:.1f}</text>',
        f'<line x1="{left}" y1="{y(lo):.1f}" x2="{right}" y2="{y(lo):.1f}" stroke="#999"/>',
        f'<text x="5" y="{y(hi):.1f}" font-size="11">{hi:.0f}</text>',
        f'<text x="5" y="{y(lo):.1f}" font-size="11">{lo:.0f}</text>',
        f'<polyline fill="none" stroke="#1f5fa8" stroke-width="1" points="{points}"/>',
    ]
    for t, label in marks:
        parts.append(f'<line x1="{x(t):.1f}" y1="{y0 + 18}" x2="{x(t):.1f}" '
                     f'y2="{y0 + height - 20}" stroke="#c33" stroke-dasharray="4"/>')
        parts.append(f'<text x="{x(t) + 3:.1f}" y="{y0 + 30}" font-size="11" fill="#c33">'
                     f'{label}</text>')
    return "\n".join(parts)


def main():
    if len(sys.argv) != 6:
        sys.exit("usage: plot_soak.py SOAK.csv OUT.svg PID KILL_S TERM_S")
    path, svg_path, pid = sys.argv[1], sys.argv[2], sys.argv[3]
    kill_s, term_s = int(sys.argv[4]), int(sys.argv[5])
    with open(path, newline="") as f:
        rows = list(csv.DictReader(f))
    if not rows:
        sys.exit(f"plot_soak.py: {path} has no rows")
    second = [int(r["second"]) for r in rows]
    rss = [float(r[f"rss_mib_{pid}"]) for r in rows]
    threads = [int(r[f"threads_{pid}"]) for r in rows]
    fds = [int(r[f"fds_{pid}"]) for r in rows]
    p99 = [float(r["p99_ms"]) for r in rows]
    lost = sum(int(r["lost"]) for r in rows)
    ok = sum(int(r["ok"]) for r in rows)
    errors = sum(int(r["errors"]) for r in rows)

    warm = [i for i, s in enumerate(second) if s <= WARMUP_S]
    after = [i for i, s in enumerate(second) if s > WARMUP_S]
    if not warm or not after:
        sys.exit("plot_soak.py: the run is shorter than its 5-minute warm-up")
    rss_at_warm = rss[warm[-1]]
    rss_growth = (max(rss[i] for i in after) - rss_at_warm) / rss_at_warm * 100
    rss_end = (rss[-1] - rss_at_warm) / rss_at_warm * 100
    # RSS swings within each minute with the load's working set (event stacks, streams' buffers;
    # the daemon gives freed memory back every 10 s), so one sample against the highest after it
    # mixes that swing with growth. Growth compares like with like: the 5th minute's highest
    # (and lowest) sample against the highest per-minute highest (lowest) after it.
    rss_minutes = {}
    for i, s in enumerate(second):
        rss_minutes.setdefault((s - 1) // 60, []).append(rss[i])
    warm_minute = (WARMUP_S - 1) // 60
    peak_warm = max(rss_minutes[warm_minute])
    floor_warm = min(rss_minutes[warm_minute])
    later = [v for m, v in rss_minutes.items() if m > warm_minute]
    peak_after = max(max(v) for v in later)
    floor_after = max(min(v) for v in later)
    peak_growth = (peak_after - peak_warm) / peak_warm * 100
    floor_growth = (floor_after - floor_warm) / floor_warm * 100
    # p99 per minute, against the first five minutes' per-second p99s.
    warm_p99 = percentile([p99[i] for i in warm if p99[i] > 0], 0.5)
    minutes = {}
    for i in after:
        if p99[i] > 0:  # seconds without an answer have no latency
            minutes.setdefault((second[i] - 1) // 60, []).append(p99[i])
    worst_minute, worst = max(((m, percentile(v, 0.5)) for m, v in minutes.items()),
                              key=lambda mv: mv[1])
    print(f"answers: {ok} ok, {errors} with an error status, {lost} lost")
    print(f"replica 1 RSS, per-minute highest: {peak_warm:.1f} MiB in minute 5, highest after "
          f"{peak_after:.1f} MiB ({peak_growth:+.1f}%)  [target < 5%: "
          f"{'met' if peak_growth < 5 else 'NOT met'}]")
    print(f"replica 1 RSS, per-minute lowest: {floor_warm:.1f} MiB in minute 5, highest after "
          f"{floor_after:.1f} MiB ({floor_growth:+.1f}%)")
    print(f"replica 1 RSS, single samples: {rss_at_warm:.1f} MiB at 5 min, peak after "
          f"{max(rss[i] for i in after):.1f} MiB ({rss_growth:+.1f}%), end {rss[-1]:.1f} MiB "
          f"({rss_end:+.1f}%) (includes the swing within a minute)")
    print(f"replica 1 threads: {threads[warm[-1]]} at 5 min, {min(threads[i] for i in after)}.."
          f"{max(threads[i] for i in after)} after, {threads[-1]} at the end")
    print(f"replica 1 fds: {fds[warm[-1]]} at 5 min, {min(fds[i] for i in after)}.."
          f"{max(fds[i] for i in after)} after, {fds[-1]} at the end")
    print(f"p99 (median of per-second p99s): first 5 min {warm_p99:.1f} ms, worst minute after "
          f"(minute {worst_minute + 1}) {worst:.1f} ms = {worst / warm_p99 if warm_p99 else 0:.2f}x "
          f"[target <= 2x: {'met' if warm_p99 and worst <= 2 * warm_p99 else 'NOT met'}]")
    print(f"lost answers: {lost} [target 0: {'met' if lost == 0 else 'NOT met'}]")

    width, height = 900, 170
    marks = [(kill_s, "SIGKILL replica 2"), (term_s, "SIGTERM replica 3")]
    panels = [
        (list(zip(second, rss)), "replica 1 RSS", "MiB"),
        (list(zip(second, threads)), "replica 1 threads", "count"),
        (list(zip(second, fds)), "replica 1 file descriptors", "count"),
        (list(zip(second, p99)), "p99 latency of the answers completed each second", "ms"),
    ]
    body = "\n".join(panel(s, t, u, i * height, height, width, marks)
                     for i, (s, t, u) in enumerate(panels))
    with open(svg_path, "w") as f:
        f.write(f'<svg xmlns="http://www.w3.org/2000/svg" width="{width}" '
                f'height="{height * len(panels)}" font-family="sans-serif">\n'
                f'<rect width="100%" height="100%" fill="white"/>\n{body}\n</svg>\n')
    print(f"plot: {svg_path}")


if __name__ == "__main__":
    main()
