# The two commands of edgegrasp: `make test` and `make nightly`. Both install
# what they need first (scripts/install-deps), so they work on a fresh machine.

CARGO ?= cargo
# .cargo/config.toml builds for x86-64-v3; an x86 CPU without its AVX2, FMA,
# BMI and F16C builds for the x86-64 baseline instead (the same numbers, slower).
V3_FLAGS := avx2 fma bmi1 bmi2 f16c movbe
ifeq ($(shell uname -m),x86_64)
ifneq ($(shell for f in $(V3_FLAGS); do grep -qw $$f /proc/cpuinfo || echo no; done),)
export RUSTFLAGS ?= -C target-cpu=x86-64
endif
endif
OUT ?= results/nightly
PICTURES ?= results/nightly_pictures

.PHONY: deps test nightly bench fuzz slurm-check

deps:
	@./scripts/install-deps

test: deps
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) test --all-targets

# The nightly regression run: the nightly suite evaluated (every stage-1
# hypothesis labelled and executed) into the run folder $(OUT) and compared
# with results/baseline.json, and the clutter-removal rounds of
# scenes/clear_nightly.toml (GSR, DR) with results/baseline_clear.json; exit 1
# on a significant drop or a crashed scene.
# Also, in $(PICTURES), a contact sheet of the suite's scenes and one scene
# with the detector's pictures.
nightly: deps
	$(CARGO) build --release
	./target/release/edgegrasp info
	./target/release/edgegrasp scene --suite scenes/nightly.toml --preview $(PICTURES)/preview.png --count 24
	./target/release/edgegrasp scene --suite scenes/nightly.toml --index 112 --out $(PICTURES)/scene_112
	./target/release/edgegrasp render --scene $(PICTURES)/scene_112/scene.json --out $(PICTURES)/scene_112/frame
	./target/release/edgegrasp detect --color $(PICTURES)/scene_112/frame/color.png --depth $(PICTURES)/scene_112/frame/depth.png \
	  --camera $(PICTURES)/scene_112/frame/camera.json --out $(PICTURES)/scene_112/detection --debug $(PICTURES)/scene_112/detection/debug
	./target/release/edgegrasp nightly --baseline results/baseline.json --out $(OUT) \
	  --clear scenes/clear_nightly.toml --clear-baseline results/baseline_clear.json

bench: deps
	MUJOCO_GL=egl $(CARGO) bench --bench render
	MUJOCO_GL=osmesa $(CARGO) bench --bench render
	$(CARGO) bench --bench step
	$(CARGO) bench --bench detector
	$(CARGO) bench --bench scene
	$(CARGO) bench --bench trial
	$(CARGO) bench --bench eval

# The readers' mutation fuzzer (tests/fuzz_readers.rs) at 100 000 inputs a
# reader, with overflow checks on; prints inputs/s per reader. `make test`
# runs the same harness at 400 inputs a reader.
fuzz: deps
	EDGEGRASP_FUZZ_ITERS=100000 $(CARGO) test --test fuzz_readers -- --nocapture

# A real single-node Slurm on this machine: 3 array shards of the smoke suite
# and a merge job, checked against a local run (scripts/slurm-check).
slurm-check: deps
	./scripts/slurm-check
