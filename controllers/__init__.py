"""Controller design on linear models: LQR with N-bar, LQ servo, LQE and DOFB (never imports MuJoCo)."""
