function run_dpm(data_dir)
% One DPM solve (backward pass with boundary lines, forward simulation from x0) of the problem
% benchmarks/dpm_compare.py wrote into data_dir; prints one line of JSON. Call with DPM's
% folder and this folder on the path.
warning('off', 'all');   % DPM's source has Latin-1 comments: one warning per call otherwise
s = load(fullfile(data_dir, 'scalars.txt'));   % name value, one per line, in the order below
names = {'r', 'egu_max', 'fuel_inv_dp', 'imax_dis', 'imax_ch', 'umin', 'uocmax', 'dt', 'beta', ...
         'fuel_zero', 'surplus', 'capacity_Ah', 'x_lo', 'x_hi', 'nx', 'u_lo', 'u_hi', 'nu', 'x0', ...
         'xf_lo', 'xf_hi', 'my_inf'};
if numel(s) ~= numel(names)
  error('run_dpm: %d scalars, expected %d', numel(s), numel(names));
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
grd.Nx{1} = v.nx;  grd.Xn{1}.lo = v.x_lo;  grd.Xn{1}.hi = v.x_hi;
grd.Nu{1} = v.nu;  grd.Un{1}.lo = v.u_lo;  grd.Un{1}.hi = v.u_hi;
grd.X0{1} = v.x0;  grd.XN{1}.lo = v.xf_lo; grd.XN{1}.hi = v.xf_hi;
prb.Ts = v.dt;
prb.N = size(W, 1);
prb.W{1} = W(:, 1)';
prb.W{2} = W(:, 2)';
options = dpm();
options.MyInf = v.my_inf;
options.BoundaryMethod = 'Line';
options.FixedGrid = 1;     % the nodes of grd, as hevdp's grid
options.Iter = 10;
options.Tol = 1e-8;
options.Waitbar = 'off';
options.Verbose = 'off';
options.Warnings = 'off';
options.SaveMap = 'on';
t0 = tic;
[res, dyn] = dpm('hevdp_series_bus', par, grd, prb, options);
wall = toc(t0);
fuel = sum(res.C{1});
printf('{"wall_s": %.17g, "fuel_l": %.17g, "x_final": %.17g, "n_stages": %d, "nx": %d, "nu": %d, "octave": "%s"}\n', ...
       wall, fuel, res.X{1}(end), prb.N, v.nx, v.nu, OCTAVE_VERSION);
end
