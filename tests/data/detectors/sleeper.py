#!/usr/bin/env python3
"""A slow external detector: answers correctly (no grasps), but only after
sleeping longer than the test's --detector-timeout."""
import json
import sys
import time

for line in sys.stdin:
    frame = json.loads(line)["frame"]
    time.sleep(1.5)
    sys.stdout.write(json.dumps({"frame": frame, "grasps": []}) + "\n")
    sys.stdout.flush()
