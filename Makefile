# Two commands on a fresh machine: `make run` and `make test`.
# After the first `make setup`, plain `cargo run --release -- …` and `cargo test --release` work too.

CARGO ?= cargo

.PHONY: setup run test bench

setup:
	@scripts/setup-mujoco.sh

# The main job: the paper's discriminator ablation at the quick config, 3 seeds (12 runs, about 95 minutes
# of training on 2 cores; cells already trained in results/ are skipped: --retrain), written to
# results/discriminator/.
run: setup
	$(CARGO) run --release -- ablation discriminator

# The whole test suite, optimized (learning tests train networks), with the wgpu backend: its
# test needs a Vulkan driver (a GPU's, or Mesa's lavapipe: apt-get install mesa-vulkan-drivers).
test: setup
	$(CARGO) test --release --features wgpu

bench: setup
	$(CARGO) run --release -- bench
