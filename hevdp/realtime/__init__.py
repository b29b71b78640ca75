"""Real-time strategies computed from the optimum, each a controller of the causal interface
(``hevdp.causal.controller``): stochastic DP, DP over a receding horizon, rules fitted to DP
optima."""
