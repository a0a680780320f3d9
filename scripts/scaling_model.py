#!/usr/bin/env python3
"""The cost model of a distributed build (docs/results/scaling.md, docs/cluster.md): model 1
(default) or, with --model global, model 2.

It follows the builder's own arithmetic (src/hierarchy/bricked_builder.cpp, run_levels): the
rows of every level split as partition() splits them, the slices each rank reads and
exchanges (needed_slices, produced_slices), level by level, and charges every row the
measured seconds per brick. Communication is counted exactly, in bytes per rank; time is
compute (the slowest rank of each level, as the levels are synchronous) + reading the input +
moving the exchanged and written bytes at the given bandwidths.

  scripts/scaling_model.py --dims 8192,8192,16384 --dtype-bytes 1 --ranks 64 512 \
      --brick-seconds 0.0027 --threads 1 --bytes-per-voxel 0.5

Model 2 (src/hierarchy/global_builder.cpp, run_levels) charges each HOOI pass and the build pass
the measured nanoseconds per voxel of the busiest rank's slab (ranks own level-0 rows), rank 0
the eigenproblems of every pass (leading_mode_pairs: the I_n x I_n Gram's, or the unfolding's
SVD when I_n exceeds the other ranks' product, at --gflops), and counts the bytes moved: the
ordered sums of Z1, Z2, Z3 (a reduce-scatter and an all-gather, 2 (N-1)/N of their size per
rank), the bases' broadcast, and the LOD sums a rank sends for coarse bricks it does not build.

  scripts/scaling_model.py --model global --dims 8192,8192,16384 --dtype-bytes 1 --ranks 64 512 \
      --hooi-ns 15.7 --build-ns 47.4 --bytes-per-voxel 0.144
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


def model_global(dims, inner, border, rank, passes, ranks, dtype_bytes, hooi_ns, build_ns, gflops, bytes_per_voxel, read_gbs,
                 net_gbs, write_gbs):
    levels = [list(dims)]
    while max(ceil_div(d, inner) for d in levels[-1]) > 1:
        levels.append([ceil_div(d, 2) for d in levels[-1]])
    grids = [[ceil_div(d, inner) for d in l] for l in levels]
    r = [min(rank, d) for d in dims]
    plane = dims[0] * dims[1]
    rows0 = [partition(grids[0][2], ranks, q) for q in range(ranks)]
    fine = [(min(dims[2], a * inner), min(dims[2], b * inner)) for a, b in rows0]
    busiest_slices = max(e - b for b, e in fine)
    # Compute: the busiest slab, every pass; rank 0's eigenproblems, every pass.
    t_hooi = passes * busiest_slices * plane * hooi_ns * 1e-9
    # leading_mode_pairs: the I_n x I_n Gram and its tridiagonal reduction, or, when I_n exceeds
    # P (the other ranks' product), the I_n x P unfolding's SVD (about 4 I_n P^2 + 8 P^3 flops).
    eigen_flops = 0
    for n in range(3):
        i, q = dims[n], r[(n + 1) % 3] * r[(n + 2) % 3]
        eigen_flops += 2 * i * i * q + 4 / 3 * i ** 3 if i <= q else 4 * i * q * q + 8 * q ** 3
    t_eigen = passes * eigen_flops / (gflops * 1e9)
    t_build = busiest_slices * plane * build_ns * 1e-9
    # Communication per rank: the HOOI's ordered sums, the bases, the LOD sums sent.
    z_bytes = 8 * (dims[0] * r[1] * r[2] + r[0] * dims[1] * r[2] + r[0] * r[1] * dims[2])
    hooi_bytes = passes * 2 * z_bytes * (ranks - 1) / ranks
    bases_bytes = 0
    for l, (d, g) in enumerate(zip(levels, grids)):
        for n in range(3):
            bases_bytes += g[n] * (min(d[n], inner + 2 * border)) * min(rank, inner + 2 * border) * 4
    lod_sent = [0] * ranks
    lod_held = [0] * ranks  # held until level 0 ends (one rank: streamed, a row per level)
    brick_sums = 8 * (min(rank, inner + 2 * border) ** 3 + 3)
    for l in range(1, len(levels)):
        g = grids[l]
        span = inner << l
        owner_rows = [partition(g[2], ranks, q) for q in range(ranks)]
        for q in range(ranks):
            b, e = fine[q]
            if b >= e:
                continue
            for row in range(b // span, ceil_div(e, span)):
                if ranks > 1 or row == 0:
                    lod_held[q] += g[0] * g[1] * brick_sums
                a, z = owner_rows[q]
                if not (a <= row < z):
                    lod_sent[q] += g[0] * g[1] * brick_sums
    t_net = (hooi_bytes + bases_bytes + max(lod_sent)) / (net_gbs * 1e9)
    read_bytes = (passes + 1) * (busiest_slices + 2 * (border if ranks > 1 else 0)) * plane * dtype_bytes
    t_read = read_bytes / (read_gbs * 1e9)
    output = dims[0] * dims[1] * dims[2] * bytes_per_voxel
    t_write = 2 * output / ranks / (write_gbs * 1e9)
    ring = (inner + 2 * border + 16) * plane * 4 * sum(1 / 4 ** l for l in range(len(levels)))
    total = t_hooi + t_eigen + t_build + t_net + t_read + t_write
    return dict(total=total, hooi=t_hooi, eigen=t_eigen, build=t_build, net=t_net, read=t_read, write=t_write, hooi_bytes=hooi_bytes,
                bases_bytes=bases_bytes, lod_sent=max(lod_sent), lod_held=max(lod_held), ring=ring, read_bytes=read_bytes,
                busiest=busiest_slices)


def main_global(a, dims):
    for n in a.ranks:
        m = model_global(dims, a.inner, a.border, a.rank, a.passes, n, a.dtype_bytes, a.hooi_ns, a.build_ns, a.gflops,
                         a.bytes_per_voxel, a.read_gbs, a.net_gbs, a.write_gbs)
        print(f"## {n} ranks: {m['total']:.0f} s = {m['total'] / 3600:.2f} h (HOOI {m['hooi']:.0f} s + rank 0's eigenproblems "
              f"{m['eigen']:.0f} s, build {m['build']:.0f} s, read {m['read']:.0f} s, network {m['net']:.1f} s, write {m['write']:.0f} s)")
        print(f"  per rank: {m['busiest']} slices at most, reads {m['read_bytes'] / 1e9:.1f} GB; sends {m['hooi_bytes'] / 1e9:.2f} GB "
              f"in the HOOI's sums, {m['lod_sent'] / 1e9:.2f} GB of LOD sums; the bases are {m['bases_bytes'] / 1e6:.1f} MB; "
              f"holds {m['ring'] / 1e9:.1f} GB of slices and at most {m['lod_held'] / 1e9:.2f} GB of LOD sums")


def main():
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--model", choices=["bricked", "global"], default="bricked")
    p.add_argument("--dims", required=True, help="X,Y,Z")
    p.add_argument("--inner", type=int, help="inner brick edge (default 28 bricked, 64 global)")
    p.add_argument("--border", type=int, help="border (default 2 bricked, 6 global)")
    p.add_argument("--rank", type=int, default=32, help="global: the bases' rank")
    p.add_argument("--passes", type=int, default=2, help="global: HOOI passes")
    p.add_argument("--hooi-ns", type=float, help="global: measured ns per voxel of one HOOI pass on one rank (reading included)")
    p.add_argument("--build-ns", type=float, help="global: measured ns per voxel of the build pass (all levels, reading included) on one rank")
    p.add_argument("--gflops", type=float, default=20.0, help="global: rank 0's LAPACK rate, GFLOP/s")
    p.add_argument("--ranks", type=int, nargs="+", required=True)
    p.add_argument("--dtype-bytes", type=int, default=1)
    p.add_argument("--brick-seconds", type=float, help="bricked: measured wall seconds per brick of one rank")
    p.add_argument("--bytes-per-voxel", type=float, default=0.5, help="container bytes per level-0 voxel")
    p.add_argument("--read-gbs", type=float, default=1.0, help="input read bandwidth per rank, GB/s")
    p.add_argument("--net-gbs", type=float, default=10.0, help="network bandwidth per rank, GB/s")
    p.add_argument("--write-gbs", type=float, default=1.0, help="write bandwidth per rank, GB/s")
    a = p.parse_args()
    dims = [int(v) for v in a.dims.split(",")]
    glob = a.model == "global"
    a.inner = a.inner or (64 if glob else 28)
    a.border = a.border if a.border is not None else (6 if glob else 2)
    if glob:
        if a.hooi_ns is None or a.build_ns is None:
            p.error("--model global needs --hooi-ns and --build-ns")
        return main_global(a, dims)
    if a.brick_seconds is None:
        p.error("--brick-seconds is required for model 1")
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
