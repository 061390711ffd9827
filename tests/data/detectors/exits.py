#!/usr/bin/env python3
"""An external detector that crashes: answers one request (no grasps), then exits."""
import json
import sys

line = sys.stdin.readline()
sys.stdout.write(json.dumps({"frame": json.loads(line)["frame"], "grasps": []}) + "\n")
sys.stdout.flush()
sys.exit(1)
