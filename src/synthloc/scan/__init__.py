"""Bring your scan: relocalise real depth frames in a room fused from a user's own RGB-D capture.

`refine` (multi-scale point-to-plane ICP against the fused mesh, small_gicp), `scanmap` (the map built once:
fused mesh, ICP target, depth renderer, mapping-frame descriptors), `retrieval` (coarse candidates), `candidates`
(rank candidates by rendered-depth agreement, refine the best, confidence), `threshold` (the "not relocalised"
threshold chosen on the mapping frames only), `evaluate` (errors, block-bootstrap intervals, outputs).
"""
