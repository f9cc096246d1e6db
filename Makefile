# RSC workspace. `make demo` and `make test` are the two commands of the README.
SHELL := /bin/bash
.DEFAULT_GOAL := help
ROOT := $(abspath $(dir $(lastword $(MAKEFILE_LIST))))
# The Python whose lock `make lock` re-pins (tools/locks.sh names the file).
PYTHON ?= python3.11

.PHONY: help setup test lint demo lock clean

help:
	@echo "make setup   create .venv, install pinned dependencies, build the workspace (idempotent)"
	@echo "make test    setup, then ruff and every test (what CI runs)"
	@echo "make demo    setup, then the closed-loop slip trial with its report"
	@echo "make lock    re-pin requirements.lock (3.11) from requirements.in; PYTHON=python3.12: requirements-py312.lock"
	@echo "make clean   remove build/ and install/ (keeps .venv)"

setup:
	@bash $(ROOT)/tools/setup.sh

test: setup
	@bash $(ROOT)/tools/test.sh

lint: setup
	@cd $(ROOT) && .venv/bin/ruff check . && .venv/bin/ruff format --check .

demo: setup
	@$(ROOT)/rsc demo

lock:
	@bash $(ROOT)/tools/lock.sh $(PYTHON)

clean:
	rm -rf $(ROOT)/build $(ROOT)/install $(ROOT)/log
