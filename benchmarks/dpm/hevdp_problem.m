function [par, v, W] = hevdp_problem(data_dir)
% The problem benchmarks/dpm_compare.py wrote into data_dir: par, the model's parameters and
% tables (hevdp_series_bus.m); v, every scalar by name (grid, bounds, DPM's MyInf); W (N x 2),
% the disturbances P_lo, P_hi per stage.
s = load(fullfile(data_dir, 'scalars.txt'));   % name value, one per line, in the order below
names = {'r', 'egu_max', 'fuel_inv_dp', 'imax_dis', 'imax_ch', 'umin', 'uocmax', 'dt', 'beta', ...
         'fuel_zero', 'surplus', 'capacity_Ah', 'x_lo', 'x_hi', 'nx', 'u_lo', 'u_hi', 'nu', 'x0', ...
         'xf_lo', 'xf_hi', 'my_inf'};
if numel(s) ~= numel(names)
  error('hevdp_problem: %d scalars, expected %d', numel(s), numel(names));
end
v = struct();
for i = 1:numel(names)
  v.(names{i}) = s(i);
end
par = struct('r', v.r, 'egu_max', v.egu_max, 'fuel_inv_dp', v.fuel_inv_dp, 'imax_dis', v.imax_dis, ...
             'imax_ch', v.imax_ch, 'umin', v.umin, 'uocmax', v.uocmax, 'dt', v.dt, 'beta', v.beta, ...
             'fuel_zero', v.fuel_zero, 'surplus', v.surplus, 'capacity_Ah', v.capacity_Ah);
par.ocv = load(fullfile(data_dir, 'ocv.txt'));
par.fuel = load(fullfile(data_dir, 'fuel.txt'));
W = load(fullfile(data_dir, 'exo.txt'));          % N x 2: P_lo, P_hi
end
