#!/usr/bin/env bash
# The documentation as CI builds it: execute the tutorials (docs/tutorials/*.py) into
# notebooks, then build the site with `mkdocs build --strict` (any warning fails: a
# broken link or anchor, a reference mkdocstrings cannot resolve, a tutorial cell that
# raises). Needs the docs extra: python3 -m pip install '.[docs]'.
#
#   bash docs/build.sh            # into a temporary folder, removed afterwards
#   bash docs/build.sh SITE_DIR   # keep the site in SITE_DIR (open SITE_DIR/index.html)
set -euo pipefail
cd "$(dirname "$0")/.."
# MkDocs' plugins print a banner about MkDocs' future on every build; it says nothing
# about this site.
export DISABLE_MKDOCS_2_WARNING=true NO_MKDOCS_2_WARNING=1
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
site="${1:-$tmp/site}"
export HIC_DOCS_NOTEBOOKS="$tmp/notebooks" HIC_DOCS_REQUIRE_EXECUTED=1
start=$SECONDS
python3 docs/execute_notebooks.py --out "$HIC_DOCS_NOTEBOOKS"
python3 -m mkdocs build --strict --site-dir "$site"
echo "docs: built in $((SECONDS - start)) s${1:+ into $site}"
