#!/usr/bin/env python3
"""A broken external detector: answers every request with a line that is not JSON."""
import sys

for line in sys.stdin:
    sys.stdout.write("grasp here, trust me\n")
    sys.stdout.flush()
