python python/examples/sb3_vs_constant.py --reuse --algos sac --seeds 1 2 3 --budgets 0 1024 2048 4096 8192
