function [X, C, I, out] = hevdp_series_bus(inp, par)
% The reference problem's series-bus model (hevdp.vehicles.series.dp_model: soc_features,
% soc_cost; battery.soc_increment) as a DPM model function, for benchmarks/dpm_compare.py.
% State: SOC inp.X{1}; input: battery current inp.U{1} (A); disturbances: inp.W{1} = P_lo,
% inp.W{2} = P_hi (W), the electrical demand without and with what braking may return.
% Returns the next SOC, the stage cost (fuel, l) and the infeasible pairs (I = 1); DPM adds
% its MyInf to those. The same tables and parameters as hevdp (par, written by the script).
x = inp.X{1};
u = inp.U{1};
at = @(tab, idx) reshape(tab(idx), size(idx));   % a table read in the shape of its index
% U_oc(SOC): linear in the table uniform in SOC on [0, 1], clamped at both ends (ocv_at)
n = numel(par.ocv);
pos = min(max(x * (n - 1), 0), n - 1);
m = min(floor(pos), n - 2);
uoc = at(par.ocv, m + 1) + (pos - m) .* (at(par.ocv, m + 2) - at(par.ocv, m + 1));
% the battery's current limits at this SOC (soc_features)
imin = -min(par.imax_ch, max((par.uocmax - uoc) / par.r, 0));
imax = min(par.imax_dis, max((uoc - par.umin) / par.r, 0));
% battery power, EGU power and the fuel rate from the table uniform in EGU power (soc_cost)
pb = uoc .* u - par.r * (u .* u);
pg = max(inp.W{1} - pb, 0);
q = min(pg * par.fuel_inv_dp, numel(par.fuel) - 1.000001);
mf = floor(q);
fr = at(par.fuel, mf + 1) + (q - mf) .* (at(par.fuel, mf + 2) - at(par.fuel, mf + 1));
fr(pg <= 0) = par.fuel_zero;
C{1} = (fr + par.beta * (u .* u) * 1e-5) * par.dt;
I = double(~((u >= imin) & (u <= imax) & (pb <= inp.W{2} + par.surplus) & (pg <= par.egu_max)));
% Coulomb counting (battery.soc_increment)
X{1} = x - u * par.dt / (3600 * par.capacity_Ah);
out.I_bat = u;
end
