"""Task setups shared by training and evaluation: env factory, conditions, evaluation band."""
