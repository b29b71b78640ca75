function run_dpm(data_dir)
% One DPM solve (backward pass with boundary lines, forward simulation from x0) of the problem
% benchmarks/dpm_compare.py wrote into data_dir; prints one line of JSON. Call with DPM's
% folder and this folder on the path.
warning('off', 'all');   % DPM's source has Latin-1 comments: one warning per call otherwise
[par, v, W] = hevdp_problem(data_dir);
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
