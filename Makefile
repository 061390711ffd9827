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
# exists: a contact sheet of the nightly suite, and three of its scenes
# (single object, packed, pile) generated, rendered with sensor noise, and
# run through the detector.
NIGHTLY_SCENES ?= 0 12 20
nightly: deps
	$(CARGO) build --release
	./target/release/edgegrasp info
	./target/release/edgegrasp scene --suite scenes/nightly.toml --preview $(OUT)/preview.png --count 24
	for i in $(NIGHTLY_SCENES); do \
	  ./target/release/edgegrasp scene --suite scenes/nightly.toml --index $$i --out $(OUT)/scene_$$i && \
	  ./target/release/edgegrasp render --scene $(OUT)/scene_$$i/scene.json --out $(OUT)/scene_$$i/frame && \
	  ./target/release/edgegrasp detect --color $(OUT)/scene_$$i/frame/color.png --depth $(OUT)/scene_$$i/frame/depth.png \
	    --camera $(OUT)/scene_$$i/frame/camera.json --out $(OUT)/scene_$$i/detection --debug $(OUT)/scene_$$i/detection/debug \
	  || exit 1; \
	done

bench: deps
	MUJOCO_GL=egl $(CARGO) bench --bench render
	MUJOCO_GL=osmesa $(CARGO) bench --bench render
	$(CARGO) bench --bench step
	$(CARGO) bench --bench detector
	$(CARGO) bench --bench scene
	$(CARGO) bench --bench trial
