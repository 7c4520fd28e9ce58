python python/examples/sb3_vs_constant.py --reuse --algos ppo --seeds 1 2 3 4 5 --budgets 0 2048 4096 8192 16384 32768
