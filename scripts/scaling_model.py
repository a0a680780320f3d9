#!/usr/bin/env python3
"""The cost model of a distributed model-1 build (docs/results/scaling.md, docs/cluster.md).

It follows the builder's own arithmetic (src/hierarchy/bricked_builder.cpp, run_levels): the
rows of every level split as partition() splits them, the slices each rank reads and
exchanges (needed_slices, produced_slices), level by level, and charges every row the
measured seconds per brick. Communication is counted exactly, in bytes per rank; time is
compute (the slowest rank of each level, as the levels are synchronous) + reading the input +
moving the exchanged and written bytes at the given bandwidths.

  scripts/scaling_model.py --dims 8192,8192,16384 --dtype-bytes 1 --ranks 64 512 \
      --brick-seconds 0.0027 --threads 1 --bytes-per-voxel 0.5
"""
import argparse
import math


def ceil_div(a, b):
    return -(-a // b)


def partition(rows, ranks, me):
    return rows * me // ranks, rows * (me + 1) // ranks


def model(dims, inner, border, ranks, dtype_bytes, brick_seconds, bytes_per_voxel, read_gbs, net_gbs, write_gbs):
    levels = [list(dims)]
    while max(ceil_div(d, inner) for d in levels[-1]) > 1:
        levels.append([ceil_div(d, 2) for d in levels[-1]])
    grids = [[ceil_div(d, inner) for d in l] for l in levels]
    half = inner // 2

    def needed(l, a, b):
        if a >= b:
            return 0, 0
        return max(0, a * inner - border), min(levels[l][2], b * inner + border)

    def produced(l, a, b):
        return min(levels[l][2], a * half), min(levels[l][2], b * half)

    compute = 0.0
    exchanged = [0] * ranks  # bytes received per rank, all levels
    per_level = []
    for l, (d, g) in enumerate(zip(levels, grids)):
        rows_per_rank = [partition(g[2], ranks, r) for r in range(ranks)]
        busiest = max(b - a for a, b in rows_per_rank)
        t = busiest * g[0] * g[1] * brick_seconds
        compute += t
        moved = 0
        if l > 0:
            plane = d[0] * d[1] * 4
            for r, (a, b) in enumerate(rows_per_rank):
                n0, n1 = needed(l, a, b)
                for q in range(ranks):
                    if q == r:
                        continue
                    p0, p1 = produced(l, *partition(grids[l - 1][2], ranks, q))
                    moved_q = max(0, min(n1, p1) - max(n0, p0)) * plane
                    exchanged[r] += moved_q
                    moved = max(moved, moved_q)
        per_level.append((l, d, g, busiest, t, moved))
    voxels = dims[0] * dims[1] * dims[2]
    a, b = partition(grids[0][2], ranks, 0)
    n0, n1 = needed(0, a, b)
    read_bytes = (n1 - n0) * dims[0] * dims[1] * dtype_bytes  # rank 0's share (the largest halo)
    output = voxels * bytes_per_voxel * 8 / 7
    bricks = sum(g[0] * g[1] * g[2] for g in grids)
    index = bricks * 96
    t_read = read_bytes / (read_gbs * 1e9)
    t_net = max(exchanged) / (net_gbs * 1e9)
    t_write = 2 * output / ranks / (write_gbs * 1e9)  # spool, then placed in the container
    return dict(levels=per_level, compute=compute, exchanged=max(exchanged), read=read_bytes, t_read=t_read, t_net=t_net,
                t_write=t_write, index=index, output=output, bricks=bricks, total=compute + t_read + t_net + t_write)


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--dims", required=True, help="X,Y,Z")
    p.add_argument("--inner", type=int, default=28)
    p.add_argument("--border", type=int, default=2)
    p.add_argument("--ranks", type=int, nargs="+", required=True)
    p.add_argument("--dtype-bytes", type=int, default=1)
    p.add_argument("--brick-seconds", type=float, required=True, help="measured wall seconds per brick of one rank")
    p.add_argument("--bytes-per-voxel", type=float, default=0.5, help="container bytes per level-0 voxel")
    p.add_argument("--read-gbs", type=float, default=1.0, help="input read bandwidth per rank, GB/s")
    p.add_argument("--net-gbs", type=float, default=10.0, help="network bandwidth per rank, GB/s")
    p.add_argument("--write-gbs", type=float, default=1.0, help="write bandwidth per rank, GB/s")
    a = p.parse_args()
    dims = [int(v) for v in a.dims.split(",")]
    for n in a.ranks:
        m = model(dims, a.inner, a.border, n, a.dtype_bytes, a.brick_seconds, a.bytes_per_voxel, a.read_gbs, a.net_gbs,
                  a.write_gbs)
        print(f"## {n} ranks: {m['total']:.0f} s = {m['total'] / 3600:.2f} h ({m['compute'] / 3600:.2f} h compute, read {m['t_read']:.0f} s, "
              f"exchange {m['t_net']:.1f} s, write {m['t_write']:.0f} s)")
        print(f"  per rank: reads {m['read'] / 1e9:.2f} GB of input, receives at most {m['exchanged'] / 1e6:.1f} MB of "
              f"slices; the job writes {m['output'] / 1e9:.1f} GB, rank 0 gathers a {m['index'] / 1e9:.2f} GB index "
              f"({m['bricks']} bricks)")
        print("  level  dims                 rows/rank(max)  compute s  largest exchange per rank")
        for l, d, g, busiest, t, moved in m["levels"]:
            print(f"  {l:5d}  {'x'.join(map(str, d)):20s} {busiest:14d}  {t:9.1f}  {moved / 1e6:10.1f} MB")


if __name__ == "__main__":
    main()
