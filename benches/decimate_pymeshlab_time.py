"""Times pymeshlab's quadric edge collapse on FAUST_r shape 000 (≈5k vertices) → 2000 vertices,
with the settings the decimation oracle test uses (optimalplacement=False, preservetopology=True).

Usage: python benches/decimate_pymeshlab_time.py [PATH_TO_000.off] [REPEATS]
Prints the median and minimum wall time of the filter call alone (loading excluded).
"""
import statistics
import sys
import time

import pymeshlab

path = sys.argv[1] if len(sys.argv) > 1 else "../shared/data/faust_r/shapes/000.off"
repeats = int(sys.argv[2]) if len(sys.argv) > 2 else 15
times = []
for _ in range(repeats):
    ms = pymeshlab.MeshSet()
    ms.load_new_mesh(path)
    t0 = time.perf_counter()
    # Closed genus-0 mesh: F = 2V - 4 faces for V = 2000 vertices.
    ms.meshing_decimation_quadric_edge_collapse(targetfacenum=3996, optimalplacement=False, preservetopology=True)
    times.append(time.perf_counter() - t0)
    assert ms.current_mesh().vertex_number() == 2000, ms.current_mesh().vertex_number()
print(f"pymeshlab 5k->2000: median {1e3 * statistics.median(times):.1f} ms, min {1e3 * min(times):.1f} ms over {repeats} runs")
