"""The three actuated joints, in the order of every per-joint array (boom, arm, bucket)."""

JOINTS = ("boom", "arm", "bucket")
