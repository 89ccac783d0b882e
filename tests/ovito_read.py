"""Read an `arrest run --dump` trajectory with OVITO's Python module (tests/it/dump.rs) and print
what OVITO sees as JSON: frame count, and per frame the particle count, positions, orientation
quaternions, aspherical shapes, type names, contact counts, the cell and the frame attributes."""
import json
import sys

from ovito.io import import_file

pipeline = import_file(sys.argv[1])
frames = []
for k in range(pipeline.source.num_frames):
    data = pipeline.compute(k)
    p = data.particles
    types = p.particle_types
    frames.append({
        "count": p.count,
        "position": p.positions[...].tolist(),
        "orientation": p["Orientation"][...].tolist(),
        "shape": p["Aspherical Shape"][...].tolist(),
        "type": [types.type_by_id(t).name for t in types[...]],
        "contacts": p["contacts"][...].tolist(),
        "cell": data.cell[...].tolist(),
        "pbc": list(data.cell.pbc),
        "timestep": int(data.attributes["Timestep"]),
        "accumulated_strain": float(data.attributes["AccumulatedStrain"]),
    })
print(json.dumps({"frames": len(frames), "data": [frames[0], frames[-1]]}))
