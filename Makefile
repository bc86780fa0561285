# One entry point for developers, README, pre-commit and CI.
#   make demo   set up (venv + train extra + build) and run the main job: the paired evaluation of the planners
#               and the committed learned agents
#   make test   set up (incl. the train, ray and docs extras), run every lint and test, build the docs
SHELL := /bin/bash
VENV ?= .venv
PY := $(VENV)/bin/python
PYTHON ?= python3
export PYO3_PYTHON := $(abspath $(PY))
export CARGO_TERM_COLOR := never

.PHONY: setup setup-train build demo demo-channel final-rows team-final-rows lint test test-rust test-python docs bench figures clean

# The dependency lists live once, in pyproject.toml; this prints those of the given extras.
DEPS = $(PY) -c 'import sys, tomllib; p = tomllib.load(open("pyproject.toml", "rb"))["project"]; \
	print(" ".join(d for d in p["dependencies"] + [d for e in sys.argv[1:] for d in p["optional-dependencies"][e]]))'

$(VENV)/.base: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q "maturin>=1.9.4,<2" $$($(DEPS) dev)
	touch $@

$(VENV)/.train: $(VENV)/.base
	$(PY) -m pip install -q $$($(DEPS) train ray team)
	touch $@

$(VENV)/.docs: $(VENV)/.base
	$(PY) -m pip install -q $$($(DEPS) docs)
	touch $@

setup: $(VENV)/.base build
setup-train: $(VENV)/.train build

# Builds the extension in release mode and installs commaware (editable) into the venv.
build: $(VENV)/.base
	$(VENV)/bin/maturin develop --release -q

# The main job: the paired evaluation of the planners and the committed agent (`agent`: train/agents/<env>_<preset>,
# torch needed) on the default scenario and a hard preset.
EVAL_ARGS ?= --env commaware/TargetTracking-v0 --scenario paper_tracking,tracking_wall \
	--policies greedy_tot,greedy_tgt,unaware,random,nonmyopic,agent --episodes 100 --out runs/main
demo: setup-train
	$(PY) -m baselines.evaluate $(EVAL_ARGS)

# The final rows: every committed agent and its baselines, once, on the test split (baselines.seeds), each run's
# result file written beside its agent (train/agents/<name>/test.json; an existing one is kept: --record refuses).
# Paired against the best baseline. Episodes: >= 500 (paper_tracking: 1000, its tr P is heavy-tailed), or fewer
# where the paired CI's half-width is already <= 5 % of the reference's mean (ChannelLearning: 200). The
# `_ppo` agents (PPO from scratch, `agent:variant=ppo`) are paired against their goal's reference: greedy J_tot
# (ChannelLearning: greedy J_chnl); `nonmyopic` is left out of their runs, its rows are the residual agent's file's
# on the same seeds (deterministic), which `python -m baselines.report --scratch` pairs with them.
FINAL = $(PY) -m baselines.evaluate --split test --no-plots
TT_POLICIES = greedy_tot,greedy_tgt,unaware,random,nonmyopic
final-rows: setup-train
	$(FINAL) --env commaware/TargetTracking-v0 --scenario paper_tracking --policies $(TT_POLICIES),agent \
		--reference nonmyopic --episodes 1000 --out runs/test/TargetTracking-v0_paper_tracking \
		--record train/agents/TargetTracking-v0_paper_tracking/test.json
	$(FINAL) --env commaware/TargetTracking-v0 --scenario paper_tracking \
		--policies greedy_tot,greedy_tgt,unaware,random,agent:variant=ppo --reference greedy_tot --episodes 1000 \
		--out runs/test/TargetTracking-v0_paper_tracking_ppo --record train/agents/TargetTracking-v0_paper_tracking_ppo/test.json
	$(FINAL) --env commaware/TargetTracking-v0 --scenario tracking_wall --policies $(TT_POLICIES),agent \
		--reference nonmyopic --episodes 500 --out runs/test/TargetTracking-v0_tracking_wall \
		--record train/agents/TargetTracking-v0_tracking_wall/test.json
	$(FINAL) --env commaware/TargetTracking-v0 --scenario tracking_wall \
		--policies greedy_tot,greedy_tgt,unaware,random,agent:variant=ppo --reference greedy_tot --episodes 500 --workers 1 \
		--out runs/test/TargetTracking-v0_tracking_wall_ppo --record train/agents/TargetTracking-v0_tracking_wall_ppo/test.json
	$(FINAL) --env commaware/TargetTracking-v0 --scenario tracking_orbit \
		--policies $(TT_POLICIES),nonmyopic:horizon=6,beam_width=8,agent \
		--reference nonmyopic --episodes 500 --out runs/test/TargetTracking-v0_tracking_orbit \
		--record train/agents/TargetTracking-v0_tracking_orbit/test.json
	$(FINAL) --env commaware/TargetTracking-v0 --scenario tracking_orbit \
		--policies greedy_tot,greedy_tgt,unaware,random,agent:variant=ppo --reference greedy_tot --episodes 500 --workers 1 \
		--out runs/test/TargetTracking-v0_tracking_orbit_ppo --record train/agents/TargetTracking-v0_tracking_orbit_ppo/test.json
	$(FINAL) --env commaware/CommAware-v0 --policies $(TT_POLICIES),agent \
		--reference greedy_tot --episodes 500 --out runs/test/CommAware-v0_paper_tracking \
		--record train/agents/CommAware-v0_paper_tracking/test.json
	$(FINAL) --env commaware/CommAware-v0 --policies greedy_tot,greedy_tgt,unaware,random,agent:variant=ppo \
		--reference greedy_tot --episodes 500 --workers 1 --out runs/test/CommAware-v0_paper_tracking_ppo \
		--record train/agents/CommAware-v0_paper_tracking_ppo/test.json
	$(FINAL) --env commaware/ChannelLearning-v0 --policies nonmyopic,chnl_optimal,greedy_chnl,random,lawnmower,agent \
		--reference nonmyopic --episodes 200 --out runs/test/ChannelLearning-v0_paper_learning \
		--record train/agents/ChannelLearning-v0_paper_learning/test.json
	$(FINAL) --env commaware/ChannelLearning-v0 --policies greedy_chnl,random,agent:variant=ppo \
		--reference greedy_chnl --episodes 200 --workers 1 --out runs/test/ChannelLearning-v0_paper_learning_ppo \
		--record train/agents/ChannelLearning-v0_paper_learning_ppo/test.json

# The test-split rows of the teams (docs/team.md): the Rust team planners, paired against N independent greedy
# planners, and the committed team agent (train/agents/team/team_tracking). Each result file is written once.
TEAM = $(PY) -m baselines.team --split test --no-plots
TEAM_POLICIES = independent:tgt,independent:trace_p,sequential:trace_p
# The receding-horizon team planner at the setting chosen on dev (H = 12, B = 16), with the two rows it is paired with.
TEAM_HORIZON_POLICIES = independent:tgt,sequential:trace_p,sequential:trace_p:horizon=12,beam_width=16
team-final-rows: setup-train
	$(TEAM) --preset team_tracking --policies $(TEAM_POLICIES) --reference independent:tgt --episodes 200 \
		--out runs/team_test/team_tracking --record docs/team_results/team_tracking_test.json
	$(TEAM) --preset team_split --policies $(TEAM_POLICIES) --reference independent:tgt --episodes 60 \
		--out runs/team_test/team_split --record docs/team_results/team_split_test.json
	$(TEAM) --preset team_tracking --policies $(TEAM_HORIZON_POLICIES) --reference independent:tgt --episodes 200 \
		--out runs/team_test/team_tracking_horizon --record docs/team_results/team_tracking_horizon_test.json
	$(TEAM) --preset team_split --policies $(TEAM_HORIZON_POLICIES) --reference independent:tgt --episodes 60 \
		--out runs/team_test/team_split_horizon --record docs/team_results/team_split_horizon_test.json
	$(TEAM) --preset team_learning --n-robots 1 --policies independent:chnl --episodes 30 \
		--out runs/team_test/team_learning_n1 --record docs/team_results/team_learning_n1_test.json
	$(TEAM) --preset team_learning --policies independent:chnl,sequential:chnl --reference independent:chnl \
		--episodes 30 --reach runs/team_test/team_learning_n1 --out runs/team_test/team_learning \
		--record docs/team_results/team_learning_test.json
	$(TEAM) --preset team_tracking --policies independent:tgt,agent --reference independent:tgt --episodes 200 \
		--out runs/team_test/team_tracking_agent --record train/agents/team/team_tracking/test.json
	$(TEAM) --preset team_tracking --policies independent:tgt,team_sb3:train/agents/team/team_tracking_indexed \
		--reference independent:tgt --episodes 200 --out runs/team_test/team_tracking_indexed \
		--record train/agents/team/team_tracking_indexed/test.json

# The channel-prediction demo (fit, predict, demo.png).
demo-channel: setup
	$(PY) -m commaware.demo --out demo.png

lint: $(VENV)/.base
	cargo fmt --all -- --check
	cargo clippy --workspace --all-targets -- -D warnings
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(PY) -m mypy.stubtest commaware._core --allowlist stubtest-allowlist.txt

# The proptest cases are the same in every run (a fixed seed; the regression files replay found failures first);
# `make test-rust PROPTEST_RNG_SEED=$$RANDOM` draws new ones.
PROPTEST_RNG_SEED ?= 20261216
test-rust:
	PROPTEST_RNG_SEED=$(PROPTEST_RNG_SEED) cargo test --workspace --exclude commaware-py

# COMMAWARE_NO_SKIP: with every extra installed, a skipped test is a missing install step: fail.
test-python: setup-train
	COMMAWARE_NO_SKIP=1 $(PY) -m pytest -q -rs

# The documentation site (mkdocs.yml, docs/) into site/. --strict: a broken link, anchor, cross-reference or
# docstring fails the build (without --quiet, which hides the warnings and so lets --strict pass).
# mkdocstrings reads `commaware` (the built extension included), `baselines` and `train`.
docs: $(VENV)/.docs build
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

test: setup-train lint test-rust test-python docs

bench: setup
	$(PY) -m benchmarks.run  # the criterion benches included (bench_criterion.py)

figures: setup
	$(PY) -m paper.figures

clean:
	rm -rf target site $(VENV)
