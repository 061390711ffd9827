# The two commands of edgegrasp: `make test` and `make nightly`. Both install
# what they need first (scripts/install-deps), so they work on a fresh machine.

CARGO ?= cargo
OUT ?= results/nightly

.PHONY: deps test nightly bench

deps:
	@./scripts/install-deps

test: deps
	$(CARGO) fmt --check
	$(CARGO) clippy --all-targets -- -D warnings
	$(CARGO) test --all-targets

# Until the evaluation lands, the main job is the best end-to-end run that
# exists: render the demo scene (colour, depth, camera, segmentation) and
# detect grasp handles on that frame.
nightly: deps
	$(CARGO) build --release
	./target/release/edgegrasp info
	./target/release/edgegrasp render --mjcf scenes/demo.xml --camera oblique --out $(OUT)/demo
	./target/release/edgegrasp detect --color $(OUT)/demo/color.png --depth $(OUT)/demo/depth.png \
	  --camera $(OUT)/demo/camera.json --out $(OUT)/demo/detection --debug $(OUT)/demo/detection/debug

bench: deps
	MUJOCO_GL=egl $(CARGO) bench --bench render
	MUJOCO_GL=osmesa $(CARGO) bench --bench render
	$(CARGO) bench --bench step
	$(CARGO) bench --bench detector
	$(CARGO) bench --bench scene
