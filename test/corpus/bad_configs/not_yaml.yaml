# expect: --config
name: paper
timing: [1, 2
