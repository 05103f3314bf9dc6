#!/usr/bin/env bash
# expect_exit.sh CODE REGEX COMMAND...: runs COMMAND and passes when it exits with CODE and its
# output (stdout and stderr together) matches the extended regular expression REGEX.
set -uo pipefail
want=$1 regex=$2
shift 2
out=$("$@" 2>&1)
got=$?
printf '%s\n' "$out"
if [[ $got -ne $want ]]; then
  echo "expect_exit: exit status $got, expected $want" >&2
  exit 1
fi
if ! grep -Eq -- "$regex" <<<"$out"; then
  echo "expect_exit: the output does not match: $regex" >&2
  exit 1
fi
echo "expect_exit: exit $got and the expected message"
